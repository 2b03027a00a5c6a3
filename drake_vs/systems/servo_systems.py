"""The servo's three LeafSystems, each a thin wrapper of one part of the servo core's tick.

The loop, once per control period: a carrier's camera pose X_WC -> CameraProjection ->
measurement -> PoseEstimator -> estimate -> ServoController (discrete state: twist
[omega; v], mode and memory) -> the carrier's twist input. Each system has one Python
callback per tick (the controller's twist and mode are state outputs, so there is no
algebraic loop).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_vs.core.camera import project
from drake_vs.core.estimation import EssentialFit
from drake_vs.core.servo import Estimate, Memory, ServoSpec, control, estimate, predict
from drake_vs.core.switching import Mode


def split_measurement(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A ``measurement`` vector (3n) as (pixels (n, 2) [px], visible (n,) bool)."""
    n = len(x) // 3
    return x[: 2 * n].reshape(n, 2), x[2 * n :] > 0.5


class CameraProjection(LeafSystem):
    """A pinhole camera looking at fixed points.

    Input ``X_WC`` (RigidTransform). Output ``measurement`` (3n): the measured (u, v) [px]
    of each point, with optional Gaussian noise, then 1 for each point in front of the
    camera, inside the image and not occluded, else 0 (see split_measurement). The
    noise is a deterministic function of (seed, time), so runs are reproducible.
    `occlusions` are (start [s], end [s], point indices) hiding those points over
    [start, end).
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
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("measurement", 3 * len(self._p_WP), self._measure)

    def _measure(self, context, output):
        pixels, depths = project(self._p_WP, self._X_WC.Eval(context), self._K)
        width, height = self._size
        u, v = pixels[:, 0], pixels[:, 1]
        visible = (depths > 0) & (u >= 0) & (u <= width) & (v >= 0) & (v <= height)
        for start, end, points in self._occlusions:
            if start <= context.get_time() < end:
                visible[points] = False
        if self._noise > 0:
            rng = np.random.default_rng((self._seed, round(context.get_time() * 1e6)))
            pixels = pixels + rng.normal(scale=self._noise, size=pixels.shape)
        output.SetFromVector(np.concatenate((pixels.ravel(), visible)))


class PoseEstimator(LeafSystem):
    """Relative pose from the measured and the desired image points (servo.estimate).

    Inputs ``measurement`` (3n) and ``twist`` (6), the command held since the last tick.
    Output ``estimate`` (a servo.Estimate).
    Discrete state, updated every `period`: the essential fit of the last tick, [valid,
    R_CW (9, row-major), t_dir (3), cost], which the held twist moves into the warm start
    of the next.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        self._measurement = self.DeclareVectorInputPort("measurement", 3 * n)
        self._twist = self.DeclareVectorInputPort("twist", 6)
        self._prior = self.DeclareDiscreteState(14)
        self._estimate = self.DeclareAbstractOutputPort(
            "estimate",
            lambda: AbstractValue.Make(object()),
            self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)

    def _calc(self, context, value):
        x = context.get_discrete_state(self._prior).value()
        stored = EssentialFit(x[1:10].reshape(3, 3), x[10:13], x[13]) if x[0] > 0.5 else None
        prior = predict(stored, self._twist.Eval(context), self._spec.period)
        pixels, visible = split_measurement(self._measurement.Eval(context))
        value.set_value(estimate(self._spec, pixels, visible, prior))

    def _update(self, context, state):
        fit = self._estimate.Eval(context).warm_start
        x = np.zeros(14) if fit is None else np.concatenate(([1.0], fit.R_CW.ravel(), fit.t_dir, [fit.cost]))
        state.get_mutable_vector(self._prior).SetFromVector(x)


class ServoController(LeafSystem):
    """The switching visual servo (or a baseline), sampled every `period` seconds (servo.control).

    Inputs ``measurement`` (3n) and ``estimate``. State outputs ``twist`` (6), [omega; v]
    in frame C [rad/s; m/s], held between updates; ``mode`` (1), a Mode; ``estimate``
    (10), the estimate the twist was computed from (as servo.Estimate.as_vector). The
    memory of servo.control is discrete state too.
    """

    def __init__(self, spec: ServoSpec):
        super().__init__()
        n = len(spec.m_desired)
        self._spec = spec
        self._measurement = self.DeclareVectorInputPort("measurement", 3 * n)
        self._estimate = self.DeclareAbstractInputPort("estimate", AbstractValue.Make(object()))
        self._twist = self.DeclareDiscreteState(6)
        self._mode = self.DeclareDiscreteState(BasicVector([float(Mode.S1)]))
        self._used = self.DeclareDiscreteState(Estimate.VECTOR_SIZE)
        self._memory = self.DeclareDiscreteState(Memory.initial(n).as_vector())
        self.DeclareStateOutputPort("twist", self._twist)
        self.DeclareStateOutputPort("mode", self._mode)
        self.DeclareStateOutputPort("estimate", self._used)
        self.DeclarePeriodicDiscreteUpdateEvent(spec.period, 0.0, self._update)

    def _update(self, context, state):
        pixels, visible = split_measurement(self._measurement.Eval(context))
        est = self._estimate.Eval(context)
        memory = Memory.from_vector(context.get_discrete_state(self._memory).value())
        mode, twist, memory = control(self._spec, memory, pixels, visible, est)
        state.get_mutable_vector(self._twist).SetFromVector(twist)
        state.get_mutable_vector(self._mode).SetAtIndex(0, float(mode))
        state.get_mutable_vector(self._used).SetFromVector(est.as_vector())
        state.get_mutable_vector(self._memory).SetFromVector(memory.as_vector())


class PoseToVector(LeafSystem):
    """Input ``X_WC`` (RigidTransform); output ``pose`` (12): the rows of [R_WC | p_WC]
    (RigidTransform.GetAsMatrix34, row-major), for Drake's vector loggers."""

    def __init__(self):
        super().__init__()
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("pose", 12, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._X_WC.Eval(context).GetAsMatrix34().ravel())
