"""Visual predictive control (Allibert, Courtial and Chaumette, IEEE T-RO 2010): at every
tick, the twists over a horizon that bring the predicted image nearest the desired one,
with every seen point kept `margin` px inside the image and the twist bounded; the
first twist is applied, and the plan shifted is the next tick's warm start.

The prediction (controller.vpc.model) moves each point, in the camera frame C, over
`horizon` ticks under the planned twists, the first `control_horizon` of them free and
the last held to the horizon's end:

- global: the 3-D model. The target points p_WP = Z* (m*, 1) (the desired view and
  depths) put in C by the estimated pose, P = R_CW p_WP + t, t at the scale the desired
  depths give, and moved rigidly (the exact motion of each held twist). The difference
  between the points seen and the model's image now is added to every prediction (the
  internal-model correction of the paper's IMC scheme), so that a biased pose does not
  bias the image the law steers. Without a translation estimate (near the goal, where
  it is lost in the noise) the points seen at their estimated depths stand for it.
- local: the interaction matrix, integrated a tick at a time from the points seen and
  their estimated depths (Z* where unknown): m += T L(m, Z) [omega; v], with the depth
  moving as dZ/dt = -v_z - Z (omega_x y - omega_y x).

The cost is weights.image times the squared image error (normalised units) summed over
the horizon and the consistent points, plus weights.twist times each free twist's
|omega|^2 + |v|^2 / Zs^2 (Zs the mean desired depth). The constraints: each point seen
now, at each predicted tick, `margin` px from every image side, or no closer than now
where it is closer already (so that the twist zero, which keeps every point where it
is, is always feasible); each twist component within controller.max_twist ([rad/s, m/s];
VPC_MAX_TWIST without it), which the core then holds the norms of omega and v to, as
for every law.

Solved by sequential quadratic programming (`solver: osqp`, the default): the
predictions are linearised about the warm start (finite differences of the compiled
prediction), the QP solved by OSQP, `iterations` times. The plan is then checked with
the full prediction: if it breaks a constraint by more than CHECK_TOLERANCE_PX, it is
scaled toward zero (halved, at most BACKTRACKS times). `solver: snopt` solves the
nonlinear program itself with SNOPT (slower; python -m drake_vs.bench measures both).

A solve that fails, or a plan that no scaling makes feasible, gives FALLBACK and the
backward motion of law (5), which moves every point toward the principal point at any
depth; the plan is dropped (the next tick starts from zero).
"""

import functools
from dataclasses import dataclass, field

import numba
import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, OsqpSolver, SnoptSolver, SolverOptions

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.camera import normalize
from drake_vs.core.law import Law, View
from drake_vs.core.laws.pbvs import held
from drake_vs.core.layout import Layout
from drake_vs.core.motion import moved_matrix34
from drake_vs.core.rotation import rotation_exp
from drake_vs.core.switching import S1, S3, Mode, pose_twist

# The plan's bound on each twist component, [rad/s, m/s], without controller.max_twist: a
# predictive plan needs one.
VPC_MAX_TWIST = (0.2, 0.1)
MODELS = ("global", "local")
SOLVERS = ("osqp", "snopt")
CHECK_TOLERANCE_PX = 0.05  # how far the full prediction may break the margin the linearised plan kept [px]
BACKTRACKS = 4  # halvings of a plan that breaks the margin, before the fallback
STEP = 1e-6  # finite-difference step of the linearisation [rad/s, m/s]
_HOLD, _FALLBACK = int(Mode.HOLD), int(Mode.FALLBACK)
_GLOBAL = 0


@dataclass
class VpcWeights:
    """The weights of the predicted cost."""

    image: float = 1.0  # on the squared image error, per point and predicted tick [1/normalised units^2]
    twist: float = 1e-3  # on each free twist's |omega|^2 + |v|^2 / Zs^2 [s^2]


@dataclass
class VpcConfig:
    """controller.vpc: the horizon, the constraints, the cost and the solver."""

    horizon: int = 10  # N_p: ticks predicted
    control_horizon: int = 2  # N_c: free twists, the last held to the horizon's end
    margin: float = 5.0  # every seen point kept this far inside the image over the horizon [px]
    model: str = "global"  # global (the estimated pose, 3-D) | local (the interaction matrix)
    weights: VpcWeights = field(default_factory=VpcWeights)
    # The earlier form of controller.max_twist [rad/s, m/s], which load_scenario moves
    # there (the bound of every law's twist now; vpc's plan keeps each component within it).
    max_twist: list[float] | None = None
    iterations: int = 2  # SQP iterations per tick (osqp)
    solver: str = "osqp"  # osqp: sequential QP | snopt: the nonlinear program


def check(config: VpcConfig, scenario) -> str | None:
    """The section's problem in one line, or None."""
    c = config
    if not 1 <= c.horizon <= 100 or not 1 <= c.control_horizon <= c.horizon:
        return f"horizon must be in 1..100 and control_horizon in 1..horizon, got {c.horizon} and {c.control_horizon}"
    if not c.margin >= 0:
        return f"margin must be non-negative [px], got {c.margin}"
    if c.model not in MODELS or c.solver not in SOLVERS:
        return f"model must be one of {', '.join(MODELS)} and solver one of {', '.join(SOLVERS)}"
    if not (c.weights.image > 0 and c.weights.twist >= 0):
        return "weights.image must be positive and weights.twist non-negative"
    if not 1 <= c.iterations <= 20:
        return f"iterations must be in 1..20, got {c.iterations}"
    return None


@dataclass(frozen=True)
class VpcParams:
    """The configuration as the step takes it, and the memory's layout: the plan's free
    twists (control_horizon x 6, [omega; v] (C)) and whether there is one."""

    config: VpcConfig
    memory: Layout

    @functools.cached_property
    def qp(self) -> "PlanQP":
        return PlanQP(6 * self.config.control_horizon)


def params(scenario, config: VpcConfig) -> VpcParams:
    return VpcParams(config, Layout(has_plan=1, plan=6 * config.control_horizon))


@numba.njit(cache=CACHE_KERNELS)
def predict(P, plan, horizon, period, model):
    """The points (horizon, n, 3) [m] in the camera frame at each of the next `horizon`
    ticks, from P (n, 3) now, under the plan (N_c, 6) of twists [omega; v] (C), its last
    held to the end: the exact rigid motion (model 0, global) or the interaction
    matrix integrated a tick at a time (1, local)."""
    n, free = P.shape[0], plan.shape[0]
    out = np.empty((horizon, n, 3))
    Q = P.copy()
    identity = np.zeros((3, 4))
    identity[0, 0] = identity[1, 1] = identity[2, 2] = 1.0
    for j in range(horizon):
        u = np.ascontiguousarray(plan[min(j, free - 1)])
        if model == _GLOBAL:
            X = moved_matrix34(identity, u, period)
            for i in range(n):
                d = Q[i] - X[:, 3]
                for k in range(3):
                    out[j, i, k] = X[0, k] * d[0] + X[1, k] * d[1] + X[2, k] * d[2]
        else:
            w, v = u[:3], u[3:]
            for i in range(n):
                z = Q[i, 2]
                x, y = Q[i, 0] / z, Q[i, 1] / z
                dx = -v[0] / z + x * v[2] / z + x * y * w[0] - (1.0 + x * x) * w[1] + y * w[2]
                dy = -v[1] / z + y * v[2] / z + (1.0 + y * y) * w[0] - x * y * w[1] - x * w[2]
                dz = -v[2] - z * (w[0] * y - w[1] * x)
                x, y, z = x + period * dx, y + period * dy, z + period * dz
                out[j, i, 0], out[j, i, 1], out[j, i, 2] = x * z, y * z, z
        Q = out[j]
    return out


@numba.njit(cache=CACHE_KERNELS)
def _terms(P, plan, horizon, period, model, offset, m_desired, in_cost, in_view, K_hat, w_image, w_twist, scale):
    """(residuals, pixels): the cost's residuals (its value their squared norm) and the
    predicted pixels (horizon, n, 2) [px] of the plan. offset (n, 2): the internal-model
    correction of the normalised points."""
    Q = predict(P, plan, horizon, period, model)
    n = P.shape[0]
    counted = in_cost.sum()
    r = np.zeros(2 * counted * horizon + 6 * plan.shape[0])
    pixels = np.empty((horizon, n, 2))
    root = np.sqrt(w_image)
    k = 0
    for j in range(horizon):
        for i in range(n):
            x = Q[j, i, 0] / Q[j, i, 2] + offset[i, 0]
            y = Q[j, i, 1] / Q[j, i, 2] + offset[i, 1]
            pixels[j, i, 0] = K_hat[0, 0] * x + K_hat[0, 1] * y + K_hat[0, 2]
            pixels[j, i, 1] = K_hat[1, 1] * y + K_hat[1, 2]
            if in_cost[i]:
                r[k], r[k + 1] = root * (x - m_desired[i, 0]), root * (y - m_desired[i, 1])
                k += 2
    root = np.sqrt(w_twist)
    for f in range(plan.shape[0]):
        for c in range(6):
            r[k] = root * plan[f, c] / (scale if c >= 3 else 1.0)
            k += 1
    return r, pixels


@numba.njit(cache=CACHE_KERNELS)
def linearised(P, plan, horizon, period, model, offset, m_desired, in_cost, in_view, K_hat, w_image, w_twist, scale):
    """(r, J_r, c, J_c): the residuals and the constraint values (each seen point's
    predicted pixel, (u, v) per tick, flattened (horizon * n * 2,)) at the plan, and their
    Jacobians with respect to the plan's entries (forward differences, STEP)."""
    args = (horizon, period, model, offset, m_desired, in_cost, in_view, K_hat, w_image, w_twist, scale)
    r, pixels = _terms(P, plan, *args)
    c = pixels.ravel().copy()
    size = plan.size
    J_r, J_c = np.empty((r.shape[0], size)), np.empty((c.shape[0], size))
    flat = plan.ravel().copy()
    for k in range(size):
        moved = flat.copy()
        moved[k] += STEP
        r_k, pixels_k = _terms(P, moved.reshape(plan.shape), *args)
        J_r[:, k] = (r_k - r) / STEP
        J_c[:, k] = (pixels_k.ravel() - c) / STEP
    return r, J_r, c, J_c


@numba.njit(cache=CACHE_KERNELS)
def bounds(pixels, in_view, horizon, width, height, margin):
    """(lower, upper) (horizon * n * 2,) [px] of the predicted pixels: margin from every
    side, or no closer than the point's pixel now (n, 2); unbounded for a point not seen."""
    n = pixels.shape[0]
    lower, upper = np.full((horizon, n, 2), -np.inf), np.full((horizon, n, 2), np.inf)
    for i in range(n):
        if in_view[i]:
            for a, size in ((0, width), (1, height)):
                lo, hi = min(margin, pixels[i, a]), max(size - margin, pixels[i, a])
                lower[:, i, a], upper[:, i, a] = lo, hi
    return lower.ravel(), upper.ravel()


class PlanQP:
    """The SQP's quadratic program over the plan's change (`size` entries), one Drake
    MathematicalProgram updated in place and solved with OSQP: one per servo, used by
    one thread."""

    def __init__(self, size: int):
        self._prog = MathematicalProgram()
        self._step = self._prog.NewContinuousVariables(size, "du")
        self._cost = self._prog.AddQuadraticCost(np.eye(size), np.zeros(size), self._step, is_convex=True)
        self._rows = self._prog.AddLinearConstraint(np.zeros((1, size)), [-np.inf], [np.inf], self._step)
        self._box = self._prog.AddBoundingBoxConstraint(np.full(size, -np.inf), np.full(size, np.inf), self._step)
        self._solver = OsqpSolver()
        self._options = SolverOptions()
        # The plan's QP is ill-conditioned (pixels against a small twist weight): OSQP's
        # default 4,000 iterations fail on some ticks of the paper's Example 1.
        settings = (("eps_abs", 1e-5), ("eps_rel", 1e-5), ("max_iter", 20000), ("polishing", 0), ("verbose", 0))
        for name, value in settings:
            self._options.SetOption(OsqpSolver.id(), name, value)

    def solve(self, H, g, A, lower, upper, box_lower, box_upper) -> np.ndarray | None:
        """argmin 1/2 du' H du + g' du subject to lower <= A du <= upper and the box; None
        when the QP has no solution."""
        self._cost.evaluator().UpdateCoefficients(H, g)
        self._rows.evaluator().UpdateCoefficients(A, lower, upper)
        self._box.evaluator().set_bounds(box_lower, box_upper)
        result = self._solver.Solve(self._prog, np.zeros(len(g)), self._options)
        if not result.is_success():
            return None
        step = result.GetSolution(self._step)
        return step if np.all(np.isfinite(step)) else None


def _problem(spec, p: VpcParams, view: View):
    """(P (n, 3) [m] the points in C now, the terms' constant arguments) of the tick, or
    None when a point lies behind the camera. The global model puts the target in C by
    the estimated pose, with the internal-model offset (n, 2) between the points seen
    and that model; without a translation estimate (at the goal it is lost in the
    noise), and for the local model, the points are the ones seen at their depths."""
    c = p.config
    m = normalize(view.pixels, spec.K_hat_inv)
    if c.model == "global" and view.t.any():
        p_WP = spec.depths_desired[:, None] * np.column_stack((spec.m_desired, np.ones(spec.n)))
        P = p_WP @ rotation_exp(view.r).T + view.t
    else:
        depths = np.where(view.depths > 0.0, view.depths, spec.depths_desired)
        P = depths[:, None] * np.column_stack((m, np.ones(spec.n)))
    if not np.all(P[:, 2] > 0.0):
        return None
    offset = np.where(view.consistent[:, None], m - P[:, :2] / P[:, 2:], 0.0)
    scale = float(np.mean(spec.depths_desired))
    w = c.weights
    model = MODELS.index(c.model)
    args = (c.horizon, spec.period, model, offset, spec.m_desired, view.consistent, view.visible, spec.K_hat)
    return P, args + (w.image, w.twist, scale)


def _plan_osqp(p: VpcParams, P, args, plan, limits, lower, upper):
    """The plan after `iterations` SQP steps from `plan`, or None when a QP fails."""
    plan = plan.copy()
    for _ in range(p.config.iterations):
        r, J_r, c, J_c = linearised(P, plan, *args)
        H = 2.0 * J_r.T @ J_r
        g = 2.0 * J_r.T @ r
        rows = np.isfinite(lower)
        flat = plan.ravel()
        step = p.qp.solve(H, g, J_c[rows], (lower - c)[rows], (upper - c)[rows], -limits - flat, limits - flat)
        if step is None:
            return None
        plan = np.clip(flat + step, -limits, limits).reshape(plan.shape)  # OSQP meets the box to its tolerance
        if np.max(np.abs(step)) < 1e-9:
            break
    return plan


def _plan_snopt(p: VpcParams, P, args, plan, limits, lower, upper):
    """The plan that SNOPT finds for the nonlinear program, from `plan`, or None."""
    shape = plan.shape
    rows = np.flatnonzero(np.isfinite(lower))

    def cost(x):
        if x.dtype == float:
            r = _terms(P, x.reshape(shape), *args)[0]
            return r @ r
        r, J_r, _, _ = linearised(P, ExtractValue(x).reshape(shape), *args)
        return AutoDiffXd(r @ r, (2.0 * J_r.T @ r) @ ExtractGradient(x))

    def constraints(x):
        if x.dtype == float:
            return _terms(P, x.reshape(shape), *args)[1].ravel()[rows]
        _, _, c, J_c = linearised(P, ExtractValue(x).reshape(shape), *args)
        return InitializeAutoDiff(c[rows], J_c[rows] @ ExtractGradient(x)).ravel()

    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(plan.size, "u")
    prog.AddCost(cost, u)
    if len(rows):
        prog.AddConstraint(constraints, lower[rows], upper[rows], u)
    prog.AddBoundingBoxConstraint(-limits, limits, u)
    result = SnoptSolver().Solve(prog, plan.ravel(), None)
    if not result.is_success():
        return None
    return result.GetSolution(u).reshape(shape)


def step(spec, p: VpcParams, view: View, memory: np.ndarray):
    """The first twist of the plan for this tick, and the plan shifted as the memory."""
    c, layout = p.config, p.memory
    if held(view):
        return _HOLD, np.zeros(6), np.zeros(layout.size(0))
    problem = _problem(spec, p, view)
    if problem is None:
        return _HOLD, np.zeros(6), np.zeros(layout.size(0))
    P, args = problem
    shape = (c.control_horizon, 6)
    plan = memory[layout.plan.slice(0)].reshape(shape) if memory[layout.has_plan.fixed] > 0.5 else np.zeros(shape)
    limits = np.tile(np.repeat(np.asarray(spec.max_twist or VPC_MAX_TWIST, dtype=float), 3), c.control_horizon)
    plan = np.clip(plan, -limits.reshape(shape), limits.reshape(shape))
    bands = spec.bands
    lower, upper = bounds(view.pixels, view.visible, c.horizon, bands.width, bands.height, c.margin)
    solve = _plan_osqp if c.solver == "osqp" else _plan_snopt
    planned = solve(p, P, args, plan, limits, lower, upper)
    for _ in range(BACKTRACKS + 1 if planned is not None else 0):
        pixels = _terms(P, planned, *args)[1].ravel()
        if np.all(pixels >= lower - CHECK_TOLERANCE_PX) and np.all(pixels <= upper + CHECK_TOLERANCE_PX):
            shifted = np.vstack((planned[1:], planned[-1:]))
            return S1, planned[0].copy(), np.concatenate(([1.0], shifted.ravel()))
        planned = 0.5 * planned
    twist = pose_twist(S3, view.r, view.t_dir, 0.0, view.error, spec.gains)
    return _FALLBACK, twist, np.zeros(layout.size(0))


LAW = Law(
    "vpc",
    step,
    config=VpcConfig,
    params=params,
    check=check,
    memory_size=lambda n, p: p.memory.size(0),
)
