"""The servo's three LeafSystems, each a thin wrapper of one part of the servo core's tick.

The loop, once per control period: a carrier's camera pose X_WC (as a vector) ->
CameraProjection -> detections -> the camera's chain (systems.camera_chain) ->
measurement -> PoseEstimator -> estimate -> ServoController (discrete state: the
command, of twist [omega; v], mode, estimate, time and the twists before, and the
memory) -> the carrier's twist input. Each system has one Python callback per tick (the
controller's command is a state output, so there is no algebraic loop).
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_vs.core.camera import STAMP, measure, stamped
from drake_vs.core.servo import Command, Estimate, ServoSpec, control, estimate, initial_memory
from drake_vs.results.trajectory import CarrierStatus


class CameraProjection(LeafSystem):
    """A pinhole camera looking at fixed points.

    Input ``pose`` (12): X_WC as the rows of [R_WC | p_WC]. Output ``detections`` (3n):
    the measured (u, v) [px] of each point, with optional Gaussian noise, then 1 for each
    point in front of the camera, inside the image and not occluded, else 0
    (camera.split_measurement). The noise is a deterministic function of (seed, time), so
    runs are reproducible.
    `occlusions` are (start [s], end [s], point indices) hiding those points over
    [start, end).
    """

    def __init__(
        self, p_WP: np.ndarray, K: np.ndarray, width: float, height: float, pixel_noise=0.0, seed=0, occlusions=()
    ):
        super().__init__()
        self._p_WP = np.ascontiguousarray(p_WP, dtype=float)
        self._K = np.ascontiguousarray(K, dtype=float)
        self._size = (float(width), float(height))
        self._noise = float(pixel_noise)
        self._seed = int(seed)
        self._occlusions = [(float(start), float(end), list(points)) for start, end, points in occlusions]
        self._pose = self.DeclareVectorInputPort("pose", 12)
        self.DeclareVectorOutputPort("detections", 3 * len(self._p_WP), self._measure)

    def _measure(self, context, output):
        x = measure(self._p_WP, self._pose.Eval(context).reshape(3, 4), self._K, *self._size)
        n = len(self._p_WP)
        for start, end, points in self._occlusions:
            if start <= context.get_time() < end:
                x[2 * n + np.asarray(points, int)] = 0.0
        if self._noise > 0:
            rng = np.random.default_rng((self._seed, round(context.get_time() * 1e6)))
            x[: 2 * n] += rng.normal(scale=self._noise, size=2 * n)
        output.SetFromVector(x)


class PoseEstimator(LeafSystem):
    """Relative pose from the measured and the desired image points (servo.estimate).

    Inputs ``measurement`` (3n + camera.STAMP: the frame that arrived, if any; with
    stamped False, 3n detections: a frame exposed and arriving now), ``prior``
    (servo.Command), the controller's last command: the twists held since, and the
    estimate whose warm start and points they move into this one's; and
    ``achieved_twist`` (6), the carrier's, which stands for the last command's twist
    (unconnected: the camera did as told).
    Output ``estimate`` (servo.Estimate.size(n)). No state: the controller holds the
    last command.
    """

    def __init__(self, spec: ServoSpec, stamped: bool = True):
        super().__init__()
        self._spec, self._stamped = spec, stamped
        self._measurement = self.DeclareVectorInputPort("measurement", 3 * spec.n + (STAMP if stamped else 0))
        self._prior = self.DeclareVectorInputPort("prior", Command.size(spec.n, spec.history))
        self._achieved = self.DeclareVectorInputPort("achieved_twist", 6)
        self.DeclareVectorOutputPort("estimate", Estimate.size(spec.n), self._calc)

    def _calc(self, context, output):
        measurement = self._measurement.Eval(context)
        if not self._stamped:
            measurement = stamped(measurement, context.get_time())
        prior, achieved = self._prior.Eval(context), _optional(self._achieved, context)
        output.SetFromVector(estimate(self._spec, measurement, prior, achieved))


class ServoController(LeafSystem):
    """The switching visual servo (or a baseline), sampled every `period` seconds (servo.control).

    Inputs ``estimate`` (servo.Estimate.size(n)), and the carrier's ``achieved_twist``
    (6, over the last tick) and ``carrier_status`` (1, a CarrierStatus; each unconnected:
    a carrier that does as told). State output ``command``
    (servo.Command.size(n, history)), held between updates: the twist [omega; v] in frame
    C [rad/s; m/s], the mode, the estimate the twist was computed from, the time and the
    twists before it (the estimator's next prior). The memory of servo.control is
    discrete state too.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        self._spec = spec
        self._estimate = self.DeclareVectorInputPort("estimate", Estimate.size(spec.n))
        self._achieved = self.DeclareVectorInputPort("achieved_twist", 6)
        self._carrier_status = self.DeclareVectorInputPort("carrier_status", 1)
        command = self.DeclareDiscreteState(Command.initial(spec.n, spec.history, spec.period))
        memory = self.DeclareDiscreteState(initial_memory(spec))
        self.DeclareStateOutputPort("command", command)
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)
        # The groups' indices as ints, which pydrake takes fastest.
        self._command, self._memory = int(command), int(memory)

    def _update(self, context, state):
        discrete = context.get_discrete_state()
        # The state's values are read-only views, and numba compiles a kernel anew for
        # read-only arrays: as copies, the kernel that the start check compiled (outside
        # the simulation, where a first run's compile can be interrupted) serves the run.
        previous, memory = discrete.value(self._command).copy(), discrete.value(self._memory).copy()
        time = context.get_time()
        achieved, status = _optional(self._achieved, context), _optional(self._carrier_status, context)
        follows = status is None or status[0] == CarrierStatus.OK
        command, memory = control(self._spec, memory, self._estimate.Eval(context), previous, time, achieved, follows)
        state.set_value(self._command, command)
        state.set_value(self._memory, memory)


def _optional(port, context) -> np.ndarray | None:
    """The value of an input port, or None when it is not connected."""
    return port.Eval(context) if port.HasValue(context) else None
