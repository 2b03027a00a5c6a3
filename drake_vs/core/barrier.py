"""A control-barrier-function (CBF) safety filter: the twist nearest a nominal one that
keeps every visible point `margin` px inside the image, for every depth in an interval.

For a visible point and an image side, the barrier is h = (distance to that side) -
margin [px], and the filter asks dh/dt >= -alpha h. The twist is held for a control
period T, so the condition is imposed at the sampling instants: with alpha T <= 1, to
first order h(t + T) >= (1 - alpha T) h(t) >= 0, every point is at least `margin` from
every side at every tick, and the margin covers the motion between ticks, as the outer
band does for Table I (assumption 1).

dh/dt is linear in the twist [omega; v] (frame C): a rotational part that needs no
depth, and a translational part proportional to 1/Z, the point's unmeasured depth. Being
affine in 1/Z, the condition holds for every Z in [depth_min, depth_max] when it holds
at both ends (as in Trimarchi, Schiano and Tron, 2024): two rows per point and side, 8n
rows in all.

The filter solves min (xi - xi_nom)' W (xi - xi_nom) subject to those rows, with W =
diag(1, 1, 1, 1/Z^2, 1/Z^2, 1/Z^2) for Z = depth_scale: a change of v counts as the
change of omega that moves the image as much at that depth. A nominal twist that meets
every row is returned unchanged, without solving.
"""

from typing import NamedTuple

import numba
import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.camera import interaction_matrix, normalize_visible, split_measurement

ROWS_PER_POINT = 8  # 4 sides x the 2 ends of the depth interval
# A QP solution may miss a row by this much, relative to the rows' scale (1 px/s, or the
# largest |lower|): OSQP's accuracy should its polishing fail.
FEASIBILITY_TOLERANCE = 1e-6


class Barrier(NamedTuple):
    """The filter's constants: margin [px], alpha [1/s], the depth interval [m] in which
    the rows hold, and depth_scale [m], which weighs v against omega in the cost."""

    margin: float
    alpha: float
    depth_min: float
    depth_max: float
    depth_scale: float


def depth_interval(depths_desired: np.ndarray, ratio: float) -> tuple[float, float]:
    """[Z_min, Z_max] [m]: the desired depths' range widened by `ratio` (>= 1) both ways,
    min(Z*) / ratio to max(Z*) * ratio. No true depth is used."""
    return float(np.min(depths_desired)) / ratio, float(np.max(depths_desired)) * ratio


@numba.njit(cache=CACHE_KERNELS)
def barrier_rows(measurement, K_hat, K_hat_inv, width, height, barrier):
    """The filter's rows (A (8n, 6), lower (8n,)): A xi >= lower, xi = [omega; v] (frame C)
    [rad/s; m/s], for every visible point of a measurement (3n, as servo's: pixels, then
    visibility), side (left, right, top, bottom) and end of the depth interval; width and
    height [px] of the image, K_hat and its inverse the controller's intrinsics. A row of
    a missing point is 0 >= -inf. A [px/s per unit twist], lower [px/s]."""
    pixels, visible = split_measurement(measurement)
    n = visible.shape[0]
    A = np.zeros((ROWS_PER_POINT * n, 6))
    lower = np.full(ROWS_PER_POINT * n, -np.inf)
    J = np.ascontiguousarray(K_hat[:2, :2])  # pixel velocity per normalised velocity
    # The interaction matrix at unit depth: its translational columns are to be divided by Z.
    L = interaction_matrix(normalize_visible(pixels, np.ones(n, np.bool_), K_hat_inv), np.ones(n))
    inverse_depths = (1.0 / barrier.depth_min, 1.0 / barrier.depth_max)
    for i in range(n):
        if not visible[i]:
            continue
        u, v = pixels[i, 0], pixels[i, 1]
        pixel_rotation = J @ np.ascontiguousarray(L[2 * i : 2 * i + 2, :3])
        pixel_translation = J @ np.ascontiguousarray(L[2 * i : 2 * i + 2, 3:])
        distances = (u, width - u, v, height - v)
        for side in range(4):
            axis, sign = side // 2, 1.0 - 2.0 * (side % 2)  # left and top: +, right and bottom: -
            h = distances[side] - barrier.margin
            for end in range(2):
                row = ROWS_PER_POINT * i + 2 * side + end
                A[row, :3] = sign * pixel_rotation[axis]
                A[row, 3:] = sign * inverse_depths[end] * pixel_translation[axis]
                lower[row] = -barrier.alpha * h
    return A, lower


@numba.njit(cache=CACHE_KERNELS)
def shortfall(A, lower, twist) -> float:
    """How far [px/s] a twist misses the rows A twist >= lower at worst (0 if it meets them)."""
    worst = 0.0
    for row in range(A.shape[0]):
        worst = max(worst, lower[row] - A[row] @ twist)
    return worst


class SafetyFilter:
    """The filter's QP, as one Drake MathematicalProgram for `rows` rows, built once and
    solved with OSQP (polished, warm-started at the nominal twist). It is updated in
    place at every solve: one per servo, used by one thread."""

    def __init__(self, rows: int, depth_scale: float):
        self._prog = MathematicalProgram()
        self._twist = self._prog.NewContinuousVariables(6, "xi")
        self._W = np.diag([1.0, 1.0, 1.0] + [depth_scale**-2] * 3)
        self._cost = self._prog.AddQuadraticCost(2.0 * self._W, np.zeros(6), self._twist, is_convex=True)
        self._rows = self._prog.AddLinearConstraint(
            np.zeros((rows, 6)), np.zeros(rows), np.full(rows, np.inf), self._twist
        )
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        for name, value in (("eps_abs", 1e-7), ("eps_rel", 1e-7), ("polishing", 1), ("verbose", 0)):
            self._options.SetOption(OsqpSolver.id(), name, value)

    def solve(self, nominal: np.ndarray, A: np.ndarray, lower: np.ndarray) -> np.ndarray | None:
        """The twist [omega; v] (frame C) [rad/s; m/s] nearest `nominal` (in W) with
        A twist >= lower (barrier_rows), or None when the QP has no solution (infeasible,
        or the solver failed)."""
        self._cost.evaluator().UpdateCoefficients(2.0 * self._W, -2.0 * self._W @ nominal)
        self._rows.evaluator().UpdateCoefficients(A, lower, np.full(len(lower), np.inf))
        result = self._solver.Solve(self._prog, nominal, self._options)
        if not result.is_success():
            return None
        twist = result.GetSolution(self._twist)
        scale = max(1.0, float(np.max(np.abs(lower[np.isfinite(lower)]), initial=0.0)))
        if not np.all(np.isfinite(twist)) or shortfall(A, lower, twist) > FEASIBILITY_TOLERANCE * scale:
            return None
        return twist
