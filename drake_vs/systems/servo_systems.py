"""The servo's three LeafSystems, each a thin wrapper of one part of the servo core's tick.

The loop, once per control period: a carrier's camera pose X_WC (as a vector) ->
CameraProjection -> measurement -> PoseEstimator -> estimate -> ServoController
(discrete state: twist [omega; v], mode and memory) -> the carrier's twist input. Each
system has one Python callback per tick (the controller's twist and mode are state
outputs, so there is no algebraic loop).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_vs.core.camera import measure
from drake_vs.core.servo import Estimate, Memory, ServoSpec, control, estimate
from drake_vs.core.switching import Mode


class CameraProjection(LeafSystem):
    """A pinhole camera looking at fixed points.

    Input ``pose`` (12): X_WC as the rows of [R_WC | p_WC]. Output ``measurement`` (3n):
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
        self.DeclareVectorOutputPort("measurement", 3 * len(self._p_WP), self._measure)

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

    Inputs ``measurement`` (3n); ``twist`` (6), the command held since the last tick;
    ``prior`` (servo.Estimate.SIZE), the last tick's estimate, whose warm start the held
    twist moves into this one's. Output ``estimate`` (servo.Estimate.SIZE). No state: the
    controller holds the last estimate and the twist.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        self._measurement = self.DeclareVectorInputPort("measurement", 3 * n)
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self._prior = self.DeclareVectorInputPort("prior", Estimate.SIZE)
        self.DeclareVectorOutputPort("estimate", Estimate.SIZE, self._calc)

    def _calc(self, context, output):
        measurement, prior, twist = (
            self._measurement.Eval(context),
            self._prior.Eval(context),
            self._twist.Eval(context),
        )
        output.SetFromVector(estimate(self._spec, measurement, prior, twist))


class ServoController(LeafSystem):
    """The switching visual servo (or a baseline), sampled every `period` seconds (servo.control).

    Inputs ``measurement`` (3n) and ``estimate`` (servo.Estimate.SIZE). State outputs
    ``twist`` (6), [omega; v] in frame C [rad/s; m/s], held between updates; ``mode``
    (1), a Mode; ``estimate`` (servo.Estimate.SIZE), the estimate the twist was
    computed from (the estimator's next prior). The memory of servo.control is discrete
    state too.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        self._measurement = self.DeclareVectorInputPort("measurement", 3 * n)
        self._estimate = self.DeclareVectorInputPort("estimate", Estimate.SIZE)
        twist = self.DeclareDiscreteState(6)
        mode = self.DeclareDiscreteState(BasicVector([float(Mode.S1)]))
        used = self.DeclareDiscreteState(Estimate.SIZE)
        memory = self.DeclareDiscreteState(Memory.initial(n))
        self.DeclareStateOutputPort("twist", twist)
        self.DeclareStateOutputPort("mode", mode)
        self.DeclareStateOutputPort("estimate", used)
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)
        # The groups' indices as ints, which pydrake takes fastest.
        self._twist, self._mode, self._used, self._memory = map(int, (twist, mode, used, memory))

    def _update(self, context, state):
        est = self._estimate.Eval(context)
        memory = context.get_discrete_state().value(self._memory)
        mode, twist, memory = control(self._spec, memory, self._measurement.Eval(context), est)
        state.set_value(self._twist, twist)
        state.set_value(self._mode, np.array([float(mode)]))
        state.set_value(self._used, est)
        state.set_value(self._memory, memory)
