"""Thin LeafSystems around the math in camera, estimation, switching and motion.

The loop, once per control period: camera pose X_WC -> CameraProjection -> pixels ->
PoseEstimator -> r, t_dir, image error -> ServoController (discrete state: twist
[omega; v] and mode) -> FreeFlyingCamera (or an arm) -> X_WC.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_vs.camera import normalize, project
from drake_vs.estimation import EstimateStatus, RelativePose, estimate_relative_pose, image_error
from drake_vs.motion import integrate_body_twist
from drake_vs.switching import ControlLaw, Mode, control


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
    """Relative pose from the measured and the desired image points.

    Inputs ``image_points`` (2n) [px] and ``visible`` (n). Outputs ``r`` (3) [rad],
    the axis-angle of R_CW; ``t_dir`` (3), the unit direction of p_CW in frame C;
    ``image_error`` (1), eq. (2) over the visible points; ``status`` (1), an
    EstimateStatus. Points are normalised with the estimated intrinsics K_hat.
    """

    def __init__(self, desired_pixels: np.ndarray, K_hat: np.ndarray, squared_error: bool = False):
        super().__init__()
        n = len(desired_pixels)
        self._K_hat_inv = np.linalg.inv(K_hat)
        self._m_desired = normalize(np.asarray(desired_pixels, dtype=float), self._K_hat_inv)
        self._squared = squared_error
        self._pixels = self.DeclareVectorInputPort("image_points", 2 * n)
        self._visible = self.DeclareVectorInputPort("visible", n)
        self._estimate = declare_cache(
            self, "estimate", self._estimate_pose, {self._pixels.ticket(), self._visible.ticket()}
        )
        prerequisites = {self._estimate.ticket()}
        for name, size, calc in (
            ("r", 3, lambda e: e[0].r),
            ("t_dir", 3, lambda e: e[0].t_dir),
            ("image_error", 1, lambda e: [e[1]]),
            ("status", 1, lambda e: [float(e[0].status)]),
        ):
            self.DeclareVectorOutputPort(name, size, self._output(calc), prerequisites_of_calc=prerequisites)

    def _estimate_pose(self, context):
        visible = self._visible.Eval(context) > 0.5
        m = normalize(self._pixels.Eval(context).reshape(-1, 2)[visible], self._K_hat_inv)
        m_desired = self._m_desired[visible]
        error = image_error(m, m_desired, self._squared) if visible.any() else np.inf
        return estimate_relative_pose(m, m_desired), error

    def _output(self, calc):
        def output(context, value):
            value.SetFromVector(calc(self._estimate.Eval(context)))

        return output


class ServoController(LeafSystem):
    """The switching visual servo (or a baseline), sampled every `period` seconds.

    Inputs ``image_points`` (2n) [px], ``visible`` (n), ``r`` (3), ``t_dir`` (3),
    ``image_error`` (1), ``status`` (1). State outputs ``twist`` (6), [omega; v] in
    frame C [rad/s; m/s], held between updates, and ``mode`` (1), a Mode.
    """

    def __init__(self, law: ControlLaw, period: float):
        super().__init__()
        n = len(law.m_desired)
        self._law = law
        self._K_hat_inv = np.linalg.inv(law.K_hat)
        sizes = (("image_points", 2 * n), ("visible", n), ("r", 3), ("t_dir", 3), ("image_error", 1), ("status", 1))
        self._inputs = [self.DeclareVectorInputPort(name, size) for name, size in sizes]
        twist = self.DeclareDiscreteState(6)
        mode = self.DeclareDiscreteState(BasicVector([float(Mode.S1)]))
        self.DeclareStateOutputPort("twist", twist)
        self.DeclareStateOutputPort("mode", mode)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context, state):
        pixels, visible, r, t_dir, error, status = (port.Eval(context) for port in self._inputs)
        pixels = pixels.reshape(-1, 2)
        pose = RelativePose(EstimateStatus(int(status[0])), r, t_dir)
        m = normalize(pixels, self._K_hat_inv)
        mode, twist = control(self._law, pixels, m, visible > 0.5, pose, float(error[0]))
        state.get_mutable_vector(0).SetFromVector(twist)
        state.get_mutable_vector(1).SetAtIndex(0, float(mode))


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
