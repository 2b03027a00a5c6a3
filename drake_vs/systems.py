"""Thin LeafSystems around the math in camera, estimation, switching and motion.

The loop, once per control period: camera pose X_WC -> CameraProjection -> pixels ->
PoseEstimator -> estimate -> ServoController (discrete state: twist [omega; v], mode
and memory) -> FreeFlyingCamera (or an arm) -> X_WC. The estimator and the controller
each call one half of the servo core's tick (drake_vs.servo).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_vs.camera import project
from drake_vs.estimation import EssentialFit
from drake_vs.motion import integrate_body_twist
from drake_vs.servo import Estimate, Memory, ServoSpec, control, estimate, next_prior, predict
from drake_vs.switching import Mode


def declare_cache(system: LeafSystem, description: str, calc, prerequisites) -> object:
    """A cache entry holding the Python object calc(context) returns."""

    def update(context, value):
        value.set_value(calc(context))

    return system.DeclareCacheEntry(
        description, ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=update), prerequisites
    )


class CameraProjection(LeafSystem):
    """A pinhole camera looking at fixed points.

    Input ``X_WC`` (RigidTransform). Outputs ``image_points`` (2n) [px], the measured
    (u, v) of each point with optional Gaussian noise; ``visible`` (n), 1 for points
    in front of the camera, inside the image and not occluded, else 0; ``depths`` (n)
    [m]. The noise is a deterministic function of (seed, time), so runs are
    reproducible. `occlusions` are (start [s], end [s], point indices) hiding those
    points over [start, end).
    """

    def __init__(
        self, p_WP: np.ndarray, K: np.ndarray, width: float, height: float, pixel_noise=0.0, seed=0, occlusions=()
    ):
        super().__init__()
        self._p_WP = np.asarray(p_WP, dtype=float)
        self._K = np.asarray(K, dtype=float)
        self._size = (float(width), float(height))
        self._noise = float(pixel_noise)
        self._seed = int(seed)
        self._occlusions = [(float(start), float(end), list(points)) for start, end, points in occlusions]
        n = len(self._p_WP)
        X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._measurement = declare_cache(self, "measurement", self._measure, {X_WC.ticket(), self.time_ticket()})
        prerequisites = {self._measurement.ticket()}
        for name, size, index in (("image_points", 2 * n, 0), ("visible", n, 1), ("depths", n, 2)):
            self.DeclareVectorOutputPort(name, size, self._output(index), prerequisites_of_calc=prerequisites)

    def _measure(self, context):
        pixels, depths = project(self._p_WP, self.get_input_port().Eval(context), self._K)
        width, height = self._size
        u, v = pixels[:, 0], pixels[:, 1]
        visible = (depths > 0) & (u >= 0) & (u <= width) & (v >= 0) & (v <= height)
        for start, end, points in self._occlusions:
            if start <= context.get_time() < end:
                visible[points] = False
        if self._noise > 0:
            rng = np.random.default_rng((self._seed, round(context.get_time() * 1e6)))
            pixels = pixels + rng.normal(scale=self._noise, size=pixels.shape)
        return pixels.ravel(), visible.astype(float), depths

    def _output(self, index):
        def calc(context, output):
            output.SetFromVector(self._measurement.Eval(context)[index])

        return calc


class PoseEstimator(LeafSystem):
    """Relative pose from the measured and the desired image points (servo.estimate).

    Inputs ``image_points`` (2n) [px], ``visible`` (n) and ``twist`` (6), the command held
    since the last tick. Output ``estimate`` (a servo.Estimate). Discrete state, updated
    every `period`: the essential fit of the last tick, [valid, R_CW (9, row-major),
    t_dir (3), cost], which the held twist moves into the warm start of the next.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        pixels = self.DeclareVectorInputPort("image_points", 2 * n)
        visible = self.DeclareVectorInputPort("visible", n)
        twist = self.DeclareVectorInputPort("twist", 6)
        self._prior = self.DeclareDiscreteState(14)
        self._estimate = declare_cache(
            self, "estimate", self._calc, {pixels.ticket(), visible.ticket(), twist.ticket(), self.xd_ticket()}
        )
        self.DeclareAbstractOutputPort(
            "estimate",
            lambda: AbstractValue.Make(object()),
            lambda context, value: value.set_value(self._estimate.Eval(context)[0]),
            prerequisites_of_calc={self._estimate.ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)

    def _calc(self, context):
        """(estimate, next prior) at this tick."""
        x = context.get_discrete_state(self._prior).value()
        stored = EssentialFit(x[1:10].reshape(3, 3), x[10:13], x[13]) if x[0] > 0.5 else None
        prior = predict(stored, self.get_input_port(2).Eval(context), self._spec.period)
        visible = self.get_input_port(1).Eval(context) > 0.5
        est = estimate(self._spec, self.get_input_port(0).Eval(context).reshape(-1, 2), visible, prior)
        return est, next_prior(est, prior)

    def _update(self, context, state):
        fit = self._estimate.Eval(context)[1]
        x = np.zeros(14) if fit is None else np.concatenate(([1.0], fit.R_CW.ravel(), fit.t_dir, [fit.cost]))
        state.get_mutable_vector(self._prior).SetFromVector(x)


class ServoController(LeafSystem):
    """The switching visual servo (or a baseline), sampled every `period` seconds (servo.control).

    Inputs ``image_points`` (2n) [px], ``visible`` (n) and ``estimate``. State outputs
    ``twist`` (6), [omega; v] in frame C [rad/s; m/s], held between updates; ``mode`` (1),
    a Mode; ``estimate`` (10), the estimate the twist was computed from (as
    servo.Estimate.as_vector). The memory of servo.control is discrete state too.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        self.DeclareVectorInputPort("image_points", 2 * n)
        self.DeclareVectorInputPort("visible", n)
        self.DeclareAbstractInputPort("estimate", AbstractValue.Make(object()))
        self._twist = self.DeclareDiscreteState(6)
        self._mode = self.DeclareDiscreteState(BasicVector([float(Mode.S1)]))
        self._used = self.DeclareDiscreteState(Estimate.VECTOR_SIZE)
        self._memory = self.DeclareDiscreteState(Memory.initial(n).as_vector())
        self.DeclareStateOutputPort("twist", self._twist)
        self.DeclareStateOutputPort("mode", self._mode)
        self.DeclareStateOutputPort("estimate", self._used)
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)

    def _update(self, context, state):
        pixels = self.get_input_port(0).Eval(context).reshape(-1, 2)
        visible = self.get_input_port(1).Eval(context) > 0.5
        est = self.get_input_port(2).Eval(context)
        memory = Memory.from_vector(context.get_discrete_state(self._memory).value())
        mode, twist, memory = control(self._spec, memory, pixels, visible, est)
        state.get_mutable_vector(self._twist).SetFromVector(twist)
        state.get_mutable_vector(self._mode).SetAtIndex(0, float(mode))
        state.get_mutable_vector(self._used).SetFromVector(est.as_vector())
        state.get_mutable_vector(self._memory).SetFromVector(memory.as_vector())


class FreeFlyingCamera(LeafSystem):
    """A camera moved exactly by the twist held on its input: the paper's simulated setting.

    Input ``twist`` (6), [omega; v] in frame C, piecewise constant with the controller's
    period. Output ``X_WC`` at any time: the pose at the last update, moved by the
    held twist since then. Discrete state: [t_last, p_WC (3), R_WC (9, column-major)].
    """

    def __init__(self, X_WC_initial: RigidTransform, period: float):
        super().__init__()
        self.DeclareVectorInputPort("twist", 6)
        self.DeclareDiscreteState(self._pack(0.0, X_WC_initial))
        self.DeclareAbstractOutputPort("X_WC", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @staticmethod
    def _pack(t: float, X_WC: RigidTransform) -> np.ndarray:
        return np.concatenate(([t], X_WC.translation(), X_WC.rotation().matrix().ravel(order="F")))

    def _calc_pose(self, context, output):
        x = context.get_discrete_state_vector().value()
        X_last = RigidTransform(RotationMatrix(x[4:].reshape(3, 3, order="F")), x[1:4])
        output.set_value(integrate_body_twist(X_last, self.get_input_port().Eval(context), context.get_time() - x[0]))

    def _update(self, context, state):
        X_WC = self.get_output_port().Eval(context)
        state.get_mutable_vector().SetFromVector(self._pack(context.get_time(), X_WC))


class PoseToVector(LeafSystem):
    """Input ``X_WC`` (RigidTransform); output ``pose`` (12): [p_WC (3), R_WC (9, row-major)],
    for Drake's vector loggers."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("pose", 12, self._calc)

    def _calc(self, context, output):
        X_WC = self.get_input_port().Eval(context)
        output.SetFromVector(np.concatenate((X_WC.translation(), X_WC.rotation().matrix().ravel())))
