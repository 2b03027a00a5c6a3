"""Relative pose from point correspondences, well conditioned from far to near.

The current camera C sees point P at p_CP = R_CW p_WP + t, where W is the desired
camera frame and t = p_CW (the desired camera centre in current camera coordinates).
With m and m* the normalised image points of P in C and W, the epipolar constraint is
m^T E m* = 0 with E = [t]x R_CW. Only the direction of t is observable.

Each estimate fits two models to the visible points and keeps the one the data
support, given the pixel noise the controller assumes:

- rotation and translation: the normalised 8-point algorithm (least squares over all
  points), then a Levenberg-Marquardt refinement of (R_CW, t/|t|) on the essential
  manifold (5 degrees of freedom) that minimises the Sampson error in pixels, started
  from the previous estimate moved by the commanded twist, or, when that no longer fits
  or is not physical, from the 8-point solution and spread directions;
- rotation only: R_CW fitted to the bearing vectors (Kabsch), refined on the
  reprojection error in pixels.

The translation is reported only when it explains the data significantly better than
a rotation alone (a likelihood-ratio test at the assumed noise): near the goal the
parallax falls below the noise, the essential matrix carries no information and the
rotation-only fit is the accurate one.

A rotation seen through a wrong K_hat shows no parallax, yet no rotation explains the
views: the true pixels are related by the homography K R K^-1, the normalised points by
G = K_hat^-1 K R K^-1 K_hat, a matrix similar to R (its eigenvalues are R's, of modulus
1), and the essential matrix is undetermined. When no rotation fits, the homography is
fitted (the normalised DLT) and, when it explains the views and is similar to a
rotation, its nearest rotation is the estimate (HOMOGRAPHY): off by K_hat's error times
the rotation, exact at the goal, where G is the identity.
"""

import enum
import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import chdtri

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.rotation import nearest_rotation, product_3x3, rotation_exp, rotation_log

MIN_POINTS = 8  # correspondences the 8-point algorithm needs: a fit from scratch
# A homography's eigenvalues (its determinant 1) are a rotation's when their moduli are
# within this of 1: a planar target turned and moved by up to about this fraction of its
# distance passes too, and is then servoed as a rotation until parallax shows.
ROTATION_LIKE_TOLERANCE = 0.02
# With a warm start the refinement of its 5 degrees of freedom goes on with fewer: this
# many leave one residual to test the fit with.
MIN_TRACKED_POINTS = 6
RANK_TOLERANCE = 1e-12  # 8-point system rank-deficient below this relative singular value
NOISE_FLOOR_PX = 1e-3  # assumed noise never below this: exact data still carries rounding
SIGNIFICANCE = 0.01  # false-alarm probability of the chi-squared tests on the residuals
RESTART_SIGNIFICANCE = 0.001  # the same, for abandoning a warm start (a restart costs 15 refinements)
RESOLVED_PARALLAX = 3.0  # noise standard deviations beyond which a parallax angle shows its sign
REFINE_ITERATIONS = 12


class EstimateStatus(enum.IntEnum):
    """What the estimator could tell from the correspondences."""

    OK = 0  # rotation and translation direction: the parallax exceeds the noise
    NO_TRANSLATION = 1  # rotation only: the parallax is within the noise (t ~ 0), t_dir is zero
    DEGENERATE = 2  # the points do not determine the pose (coplanar, symmetric, ...)
    TOO_FEW_POINTS = 3  # fewer than MIN_POINTS correspondences
    # rotation only, from the homography of the two views: no parallax, and no rotation
    # alone explains them through K_hat (K_hat is off); t_dir is zero
    HOMOGRAPHY = 4


@dataclass(frozen=True)
class EssentialFit:
    """A refined essential-matrix fit: R_CW (3, 3), t_dir (3,) unit, and its cost, the sum
    of squared Sampson residuals [px^2]. The estimator's memory from tick to tick."""

    R_CW: np.ndarray
    t_dir: np.ndarray
    cost: float


@dataclass(frozen=True)
class RelativePose:
    """Estimated displacement of the current camera C from the desired one W.

    r: axis-angle [rad] of R_CW (the rotation from current to desired); t_dir: unit
    vector along t = p_CW in frame C, zero unless `status` is OK. parallax [rad]: the
    mean angle between each point's current ray and its desired ray turned by R_CW, the
    part of the image error due to translation (zero without translation).
    residual_px: the RMS residual of the chosen model [px]. essential: the refined
    essential-matrix fit, whichever model was chosen (None if there was none).
    """

    status: EstimateStatus
    r: np.ndarray
    t_dir: np.ndarray
    parallax: float = 0.0
    residual_px: float = 0.0
    essential: EssentialFit | None = None


_ZERO = np.zeros(3)


# The kernels below run at every control tick and are compiled with numba: with numpy,
# whose per-call overhead dominates on 3x3 and 9x9 matrices, they would cost several
# times more (python -m drake_vs.bench).


@numba.njit(cache=CACHE_KERNELS)
def _hartley(m: np.ndarray):
    """Hartley's normalisation of points m (n, 2): (T, x, y) with (x, y) = T m, the
    centroid at the origin and the mean distance from it sqrt(2)."""
    n = m.shape[0]
    cx = m[:, 0].sum() / n
    cy = m[:, 1].sum() / n
    x = m[:, 0] - cx
    y = m[:, 1] - cy
    scale = np.sqrt(2.0) * n / np.sqrt(x * x + y * y).sum()
    T = np.array([[scale, 0.0, -scale * cx], [0.0, scale, -scale * cy], [0.0, 0.0, 1.0]])
    return T, scale * x, scale * y


@numba.njit(cache=CACHE_KERNELS)
def essential_matrix(m: np.ndarray, m_desired: np.ndarray, rank_tolerance: float):
    """Least-squares E with m^T E m* = 0, projected onto the essential manifold.

    Returns (full_rank, U, Vt): E = U diag(1, 1, 0) Vt with det U = det Vt = 1, and
    full_rank False when the linear system has a null space of more than one
    dimension (its eighth singular value is below rank_tolerance times the largest);
    U and Vt then mean nothing.
    """
    T, x, y = _hartley(m)
    T_desired, xd, yd = _hartley(m_desired)
    n = m.shape[0]
    # Row i is kron([x, y, 1], [xd, yd, 1]); padded to 9 rows so that the thin SVD
    # spans the null space.
    A = np.zeros((max(n, 9), 9))
    for i in range(n):
        A[i] = (x[i] * xd[i], x[i] * yd[i], x[i], y[i] * xd[i], y[i] * yd[i], y[i], xd[i], yd[i], 1.0)
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    full_rank = s[7] >= rank_tolerance * s[0]
    E = T.T @ np.ascontiguousarray(Vt[8]).reshape(3, 3) @ T_desired
    U, _, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    return full_rank, np.ascontiguousarray(U), np.ascontiguousarray(Vt)


@numba.njit(cache=CACHE_KERNELS)
def _cross(a0, a1, a2, b0, b1, b2):
    """a x b for vectors given by their components: a tuple, no allocation."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=CACHE_KERNELS)
def _turned(R: np.ndarray, m_desired: np.ndarray, i: int):
    """R (x*, y*, 1) for the desired point i: its ray turned into frame C, a tuple."""
    xd, yd = m_desired[i, 0], m_desired[i, 1]
    return (
        R[0, 0] * xd + R[0, 1] * yd + R[0, 2],
        R[1, 0] * xd + R[1, 1] * yd + R[1, 2],
        R[2, 0] * xd + R[2, 1] * yd + R[2, 2],
    )


@numba.njit(cache=CACHE_KERNELS)
def _cheirality(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """(in_front, behind): how many points lie in front of both cameras for (R_CW, t), and
    for (R_CW, -t)."""
    in_front, behind = 0, 0
    for i in range(m.shape[0]):
        x0, x1 = m[i, 0], m[i, 1]
        # y = R m*, and Z m = Z* y + t. With m = (x0, x1, 1), the first two rows of
        # m x (Z* y + t) = 0 read a Z* = b, and Z = Z* y_z + t_z. Both depths are
        # computed times |a|^2 > 0, which keeps their signs.
        y0, y1, y2 = _turned(R, m_desired, i)
        a0 = y2 * x0 - y0
        a1 = y2 * x1 - y1
        depth_desired = a0 * (t[0] - t[2] * x0) + a1 * (t[1] - t[2] * x1)
        depth = depth_desired * y2 + t[2] * (a0 * a0 + a1 * a1)
        if depth_desired > 0 and depth > 0:
            in_front += 1
        elif depth_desired < 0 and depth < 0:
            behind += 1  # in front of both cameras for -t
    return in_front, behind


@numba.njit(cache=CACHE_KERNELS)
def _most_in_front(rotations, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """Among (R, +-t) for R in rotations, the pair that puts the most points in front of
    both cameras (cheirality)."""
    best_count, best_R, best_sign = -1, rotations[0], 1.0
    for R in rotations:
        in_front, behind = _cheirality(R, t, m, m_desired)
        if in_front > best_count:
            best_count, best_R, best_sign = in_front, R, 1.0
        if behind > best_count:
            best_count, best_R, best_sign = behind, R, -1.0
    return best_R, best_sign * t


@numba.njit(cache=CACHE_KERNELS)
def decompose_essential(U: np.ndarray, Vt: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """Picks, among the four (R_CW, t_dir) factors of E = U diag(1, 1, 0) Vt, the one
    that puts the most points in front of both cameras (cheirality)."""
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rotations = (U @ W @ Vt, U @ np.ascontiguousarray(W.T) @ Vt)
    return _most_in_front(rotations, np.ascontiguousarray(U[:, 2]), m, m_desired)


@numba.njit(cache=CACHE_KERNELS)
def resolve_cheirality(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """The factor of E = [t]x R_CW, among (R, +-t) and its twisted pair (R turned by pi
    about t, +-t), that puts the most points in front of both cameras. All four have the
    same Sampson error: a refinement may end on any of them."""
    return _most_in_front((R, product_3x3(rotation_exp(np.pi * t), R)), t, m, m_desired)


@numba.njit(cache=CACHE_KERNELS)
def _tangent_basis(t: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to the unit vector t and to each other."""
    B = np.empty((2, 3))
    h = (1.0, 0.0, 0.0) if abs(t[0]) < 0.9 else (0.0, 1.0, 0.0)
    c = _cross(t[0], t[1], t[2], h[0], h[1], h[2])
    norm = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    B[0] = c[0] / norm, c[1] / norm, c[2] / norm
    B[1] = _cross(t[0], t[1], t[2], B[0, 0], B[0, 1], B[0, 2])
    return B


@numba.njit(cache=CACHE_KERNELS)
def _sampson(R: np.ndarray, t: np.ndarray, B: np.ndarray, m: np.ndarray, m_desired: np.ndarray, A: np.ndarray, e, J):
    """Fills e (n) with the Sampson residuals [px] of the current points for E = [t]x R and
    J (n, 5) with their derivatives in (dtheta (3), beta (2)): R -> exp(dtheta) R and
    t -> t + B^T beta. The desired view is taken as exact; the pixel noise of the current
    view enters through A, the pixel-to-normalised block of K_hat^-1. Returns e.e."""
    M00 = A[0, 0] * A[0, 0] + A[0, 1] * A[0, 1]  # A A^T
    M01 = A[0, 0] * A[1, 0] + A[0, 1] * A[1, 1]
    M11 = A[1, 0] * A[1, 0] + A[1, 1] * A[1, 1]
    cost = 0.0
    for i in range(m.shape[0]):
        x, y = m[i, 0], m[i, 1]
        q0, q1, q2 = _turned(R, m_desired, i)
        g0, g1, g2 = _cross(t[0], t[1], t[2], q0, q1, q2)  # E m*
        f = x * g0 + y * g1 + g2
        # d = |A^T g_xy|: the standard deviation of f per pixel of noise.
        h0, h1 = M00 * g0 + M01 * g1, M01 * g0 + M11 * g1
        d = math.sqrt(g0 * h0 + g1 * h1)
        ei = f / d
        e[i] = ei
        cost += ei * ei
        # The rotation: df = dtheta . (q x (m x t)); dg = t x (dtheta x q).
        mt = _cross(x, y, 1.0, t[0], t[1], t[2])
        df = _cross(q0, q1, q2, mt[0], mt[1], mt[2])
        for k in range(3):
            w = (0.0, -q2, q1) if k == 0 else ((q2, 0.0, -q0) if k == 1 else (-q1, q0, 0.0))
            dg = _cross(t[0], t[1], t[2], w[0], w[1], w[2])
            J[i, k] = (df[k] - ei * (h0 * dg[0] + h1 * dg[1]) / d) / d
        # The translation: df = beta . B (q x m); dg = (B^T beta) x q.
        qm = _cross(q0, q1, q2, x, y, 1.0)
        for k in range(2):
            dg = _cross(B[k, 0], B[k, 1], B[k, 2], q0, q1, q2)
            dfk = B[k, 0] * qm[0] + B[k, 1] * qm[1] + B[k, 2] * qm[2]
            J[i, 3 + k] = (dfk - ei * (h0 * dg[0] + h1 * dg[1]) / d) / d
    return cost


@numba.njit(cache=CACHE_KERNELS)
def _solve_damped(H: np.ndarray, g: np.ndarray, damping: float, ridge: float) -> np.ndarray:
    """x with (H + damping diag(H) + ridge I) x = g, for a symmetric positive semi-definite
    H (k, k) and ridge > 0: a Cholesky solve, which at k = 3 or 5 costs a fraction of a
    LAPACK call."""
    k = H.shape[0]
    L = np.zeros((k, k))
    for i in range(k):
        for j in range(i + 1):
            a = H[i, j] + (damping * H[i, i] + ridge if i == j else 0.0)
            for p in range(j):
                a -= L[i, p] * L[j, p]
            L[i, j] = math.sqrt(a) if i == j else a / L[j, j]
    x = np.empty(k)
    for i in range(k):  # L y = g
        a = g[i]
        for p in range(i):
            a -= L[i, p] * x[p]
        x[i] = a / L[i, i]
    for i in range(k - 1, -1, -1):  # L^T x = y
        a = x[i]
        for p in range(i + 1, k):
            a -= L[p, i] * x[p]
        x[i] = a / L[i, i]
    return x


@numba.njit(cache=CACHE_KERNELS)
def _normal_equations(J: np.ndarray, e: np.ndarray):
    """(J^T J, J^T e) for J (m, k) and e (m,), in loops: at k = 3 or 5, a BLAS call costs
    more than the arithmetic."""
    m, k = J.shape
    H, g = np.zeros((k, k)), np.zeros(k)
    for i in range(m):
        for a in range(k):
            g[a] += J[i, a] * e[i]
            for b in range(a + 1):
                H[a, b] += J[i, a] * J[i, b]
    for a in range(k):
        for b in range(a):
            H[b, a] = H[a, b]
    return H, g


@numba.njit(cache=CACHE_KERNELS)
def refine_essential(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray, A: np.ndarray, iterations):
    """Levenberg-Marquardt on the Sampson error over (R_CW, t_dir), from a start (R, t).

    Returns (R_CW, t_dir, cost [px^2])."""
    n = m.shape[0]
    e, J = np.empty(n), np.empty((n, 5))
    e_new, J_new = np.empty(n), np.empty((n, 5))
    B = _tangent_basis(t)
    cost = _sampson(R, t, B, m, m_desired, A, e, J)
    damping = 1e-3
    for _ in range(iterations):
        H, gradient = _normal_equations(J, e)
        if gradient @ gradient <= 1e-24 * (1.0 + cost):
            break  # at a minimum
        accepted = False
        for _ in range(6):
            step = -_solve_damped(H, gradient, damping, damping * 1e-12)
            R_new = product_3x3(rotation_exp(step[:3]), R)
            t_new = t + step[3] * B[0] + step[4] * B[1]
            t_new /= math.sqrt(t_new @ t_new)
            B_new = _tangent_basis(t_new)
            cost_new = _sampson(R_new, t_new, B_new, m, m_desired, A, e_new, J_new)
            if cost_new < cost:
                done = cost - cost_new <= 1e-6 * cost + 1e-12  # the noise makes any finer pointless
                R, t, B, cost = R_new, t_new, B_new, cost_new
                e, e_new, J, J_new = e_new, e, J_new, J
                damping = max(0.1 * damping, 1e-9)
                accepted = True
                break
            damping *= 10.0
        if not accepted or done:
            break
    return R, t, cost


@numba.njit(cache=CACHE_KERNELS)
def fit_rotation(m: np.ndarray, m_desired: np.ndarray, K2: np.ndarray, iterations):
    """The rotation-only model m ~ R_CW m*: Kabsch on the bearing vectors, then Gauss-Newton
    on the reprojection error in pixels (K2: the focal block of K_hat).

    Returns (R_CW, cost [px^2]); the cost is infinite when a desired ray turned by R_CW
    points behind the camera (no rotation explains the view)."""
    n = m.shape[0]
    H = np.zeros((3, 3))
    for i in range(n):
        b = (m[i, 0], m[i, 1], 1.0)
        bd = (m_desired[i, 0], m_desired[i, 1], 1.0)
        scale = 1.0 / math.sqrt((b[0] * b[0] + b[1] * b[1] + 1.0) * (bd[0] * bd[0] + bd[1] * bd[1] + 1.0))
        for j in range(3):
            for k in range(3):
                H[j, k] += scale * b[j] * bd[k]
    R = nearest_rotation(H)
    r, J = np.empty(2 * n), np.empty((2 * n, 3))
    r_new, J_new = np.empty(2 * n), np.empty((2 * n, 3))
    cost = _reprojection(R, m, m_desired, K2, r, J)
    for _ in range(iterations):
        if not cost < np.inf:
            break
        H, gradient = _normal_equations(J, r)
        step = -_solve_damped(H, gradient, 0.0, 1e-12)
        R_new = product_3x3(rotation_exp(step), R)
        cost_new = _reprojection(R_new, m, m_desired, K2, r_new, J_new)
        if not cost_new < cost:
            break
        R, cost = R_new, cost_new
        r, r_new, J, J_new = r_new, r, J_new, J
    return R, cost


@numba.njit(cache=CACHE_KERNELS)
def _reprojection(R: np.ndarray, m: np.ndarray, m_desired: np.ndarray, K2: np.ndarray, r, J) -> float:
    """Fills r (2n) with the residuals [px] of m against the desired points turned by R,
    and J (2n, 3) with their derivatives for R -> exp(dtheta) R. Returns r.r, infinite
    when a turned ray points behind the camera."""
    cost = 0.0
    for i in range(m.shape[0]):
        q0, q1, q2 = _turned(R, m_desired, i)
        if q2 <= 1e-9:
            return np.inf
        x, y = q0 / q2, q1 / q2
        dx, dy = m[i, 0] - x, m[i, 1] - y
        r[2 * i] = K2[0, 0] * dx + K2[0, 1] * dy
        r[2 * i + 1] = K2[1, 0] * dx + K2[1, 1] * dy
        cost += r[2 * i] ** 2 + r[2 * i + 1] ** 2
        # The residual m - pi(q) moves by -dpi/dq dq, with dq = dtheta x q = -[q]x dtheta:
        # dpi/dq [q]x = [[x y, -(1 + x^2), y], [1 + y^2, -x y, -x]], the rotational part of
        # the interaction matrix.
        a0, a1, a2 = x * y, -(1.0 + x * x), y
        c0, c1, c2 = 1.0 + y * y, -x * y, -x
        J[2 * i, 0] = K2[0, 0] * a0 + K2[0, 1] * c0
        J[2 * i, 1] = K2[0, 0] * a1 + K2[0, 1] * c1
        J[2 * i, 2] = K2[0, 0] * a2 + K2[0, 1] * c2
        J[2 * i + 1, 0] = K2[1, 0] * a0 + K2[1, 1] * c0
        J[2 * i + 1, 1] = K2[1, 0] * a1 + K2[1, 1] * c1
        J[2 * i + 1, 2] = K2[1, 0] * a2 + K2[1, 1] * c2
    return cost


@numba.njit(cache=CACHE_KERNELS)
def fit_homography(m: np.ndarray, m_desired: np.ndarray, K2: np.ndarray):
    """The homography m ~ G m* of normalised points m, m_desired (n, 2), n >= 4, by the
    normalised DLT (Hartley), scaled to determinant 1: (G (3, 3), cost [px^2]), the cost
    the sum of squared residuals of m against G m* in pixels (K2: the focal block of
    K_hat); infinite when a mapped point lies behind the camera or G is singular."""
    n = m.shape[0]
    T, x, y = _hartley(m)
    T_desired, xd, yd = _hartley(m_desired)
    A = np.zeros((2 * n, 9))
    for i in range(n):
        X = (xd[i], yd[i], 1.0)
        for k in range(3):
            A[2 * i, k] = -X[k]
            A[2 * i, 6 + k] = x[i] * X[k]
            A[2 * i + 1, 3 + k] = -X[k]
            A[2 * i + 1, 6 + k] = y[i] * X[k]
    _, _, Vt = np.linalg.svd(A)
    G = np.linalg.solve(T, np.ascontiguousarray(Vt[8]).reshape(3, 3) @ T_desired)
    det = np.linalg.det(G)
    if det == 0.0:
        return np.eye(3), np.inf
    G = G * (np.sign(det) / abs(det) ** (1.0 / 3.0))
    cost = 0.0
    for i in range(n):
        q0 = G[0, 0] * m_desired[i, 0] + G[0, 1] * m_desired[i, 1] + G[0, 2]
        q1 = G[1, 0] * m_desired[i, 0] + G[1, 1] * m_desired[i, 1] + G[1, 2]
        q2 = G[2, 0] * m_desired[i, 0] + G[2, 1] * m_desired[i, 1] + G[2, 2]
        if q2 <= 1e-9:
            return G, np.inf
        dx, dy = m[i, 0] - q0 / q2, m[i, 1] - q1 / q2
        cost += (K2[0, 0] * dx + K2[0, 1] * dy) ** 2 + (K2[1, 1] * dy) ** 2
    return G, cost


@numba.njit(cache=CACHE_KERNELS)
def rotation_like(G: np.ndarray) -> bool:
    """Whether a homography of determinant 1 is similar to a rotation: every eigenvalue's
    modulus within ROTATION_LIKE_TOLERANCE of 1."""
    for value in np.linalg.eigvals(G.astype(np.complex128)):
        if abs(abs(value) - 1.0) > ROTATION_LIKE_TOLERANCE:
            return False
    return True


@numba.njit(cache=CACHE_KERNELS)
def signed_parallax(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """(parallax, lowest, highest) [rad]: the mean angle between each point's current ray
    m and its desired ray turned into frame C, R_CW m*, weighted by |t x m| (a point at
    the epipole shows no parallax) and signed positive when the current ray lies between
    the turned desired ray and t, as it does for a point in front of both cameras; and
    the lowest and highest of those angles.

    With exact data and the true (R_CW, t_dir), every angle is positive: the sign is the
    cheirality of the translation, and the mean vanishes with t."""
    total, weights, lowest, highest = 0.0, 0.0, np.inf, -np.inf
    for i in range(m.shape[0]):
        x, y = m[i, 0], m[i, 1]
        q0, q1, q2 = _turned(R, m_desired, i)
        normal = _cross(t[0], t[1], t[2], x, y, 1.0)  # t x m
        w = math.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
        if w < 1e-12:
            continue
        mq = _cross(x, y, 1.0, q0, q1, q2)  # m x q, |m x q| = |m| |q| sin(angle)
        sine = (mq[0] * normal[0] + mq[1] * normal[1] + mq[2] * normal[2]) / w
        angle = math.atan2(sine, x * q0 + y * q1 + q2)
        w /= math.sqrt(x * x + y * y + 1.0)
        total += w * angle
        weights += w
        lowest, highest = min(lowest, angle), max(highest, angle)
    if weights == 0.0:
        return 0.0, 0.0, 0.0
    return total / weights, lowest, highest


@functools.cache
def chi2_quantile(dof: int, significance: float = SIGNIFICANCE) -> float:
    """The (1 - significance) quantile of chi-squared with dof degrees of freedom."""
    return float(chdtri(dof, 1.0 - (1.0 - significance)))  # chi2.ppf's own arithmetic, without scipy.stats


def chi2_thresholds(n: int) -> np.ndarray:
    """The four quantiles `relative_pose` tests with, for n points: [translation
    significant (n + 2 dof), warm start abandoned (n - 5 dof, at RESTART_SIGNIFICANCE),
    rotation-only fit within the noise (2n - 3 dof), homography within the noise (2n - 8
    dof, at RESTART_SIGNIFICANCE: the DLT is not the likeliest fit)]; zeros below
    MIN_TRACKED_POINTS (unused)."""
    if n < MIN_TRACKED_POINTS:
        return np.zeros(4)
    return np.array(
        (
            chi2_quantile(n + 2),
            chi2_quantile(n - 5, RESTART_SIGNIFICANCE),
            chi2_quantile(2 * n - 3),
            chi2_quantile(2 * n - 8, RESTART_SIGNIFICANCE),
        )
    )


@dataclass(frozen=True)
class NoiseModel:
    """The pixel noise an estimate assumes, in the forms the kernels use: K2 (2, 2), the
    focal block of K_hat [px]; A (2, 2), its inverse (pixel to normalised); variance
    [px^2] (at least NOISE_FLOOR_PX squared); angle_noise [rad], the noise of a ray's angle."""

    K2: np.ndarray
    A: np.ndarray
    variance: float
    angle_noise: float

    @staticmethod
    def of(K_hat: np.ndarray, pixel_noise: float) -> "NoiseModel":
        fx, s, fy = float(K_hat[0, 0]), float(K_hat[0, 1]), float(K_hat[1, 1])
        K2, A = np.array(((fx, s), (0.0, fy))), np.array(((1.0 / fx, -s / (fx * fy)), (0.0, 1.0 / fy)))
        noise = max(pixel_noise, NOISE_FLOOR_PX)
        return NoiseModel(K2, A, noise**2, noise * max(A[0, 0], A[1, 1]))


# Starting directions of t for a restart: with few points the Sampson error has local
# minima, and the 8-point solution alone is often in the wrong basin.
_START_DIRECTIONS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -1, 1], [-1, 1, 1], [1, 1, -1]], float)
_START_DIRECTIONS /= np.linalg.norm(_START_DIRECTIONS, axis=1, keepdims=True)
_OK, _NO_TRANSLATION = int(EstimateStatus.OK), int(EstimateStatus.NO_TRANSLATION)
_DEGENERATE, _TOO_FEW_POINTS = int(EstimateStatus.DEGENERATE), int(EstimateStatus.TOO_FEW_POINTS)
_HOMOGRAPHY = int(EstimateStatus.HOMOGRAPHY)


@numba.njit(cache=CACHE_KERNELS)
def _refined(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray, A: np.ndarray):
    """The refinement from (R_CW, t_dir), resolved by cheirality: (R_CW, t_dir, cost [px^2])."""
    R, t, cost = refine_essential(np.ascontiguousarray(R), np.ascontiguousarray(t), m, m_desired, A, REFINE_ITERATIONS)
    R, t = resolve_cheirality(R, t, m, m_desired)
    return R, t, cost


@numba.njit(cache=CACHE_KERNELS)
def _physical(R: np.ndarray, t: np.ndarray, m: np.ndarray, m_desired: np.ndarray, angle_noise: float) -> bool:
    """Whether no point lies behind a camera by more than the noise can explain: for the
    sign of t that the mean parallax favours, no parallax angle below -RESOLVED_PARALLAX
    times angle_noise (the noise of a ray's angle [rad]). The Sampson error is blind to
    cheirality, and with few points or a wrong K_hat its lowest minimum can explain the
    views with a point behind a camera."""
    parallax, lowest, highest = signed_parallax(R, t, m, m_desired)
    worst = lowest if parallax >= 0.0 else -highest
    return worst >= -RESOLVED_PARALLAX * angle_noise


@numba.njit(cache=CACHE_KERNELS)
def _best_restart(m, m_desired, A, R_rotation, use_rotation: bool, angle_noise: float):
    """A refinement from scratch: (found, R_CW, t_dir, cost). The starts are the 8-point
    solution, then its rotation and (if use_rotation) the rotation-only fit's, each with
    every starting direction (the sign of t does not change the Sampson error). The
    result is the physical refinement of lowest cost (the first, among equals), or the
    lowest of all if none is physical. Not found when the 8-point system is
    rank-deficient: the views are then a rotation, or no essential matrix is determined."""
    full_rank, U, Vt = essential_matrix(m, m_desired, RANK_TOLERANCE)
    if not full_rank:
        return False, np.eye(3), np.zeros(3), np.inf
    R_8, t_8 = decompose_essential(U, Vt, m, m_desired)
    directions = _START_DIRECTIONS.shape[0]
    best_R, best_t, best_cost = _refined(R_8, t_8, m, m_desired, A)
    any_physical = _physical(best_R, best_t, m, m_desired, angle_noise)
    for k in range((2 if use_rotation else 1) * directions):
        R_start = R_8 if k < directions else R_rotation
        R, t, cost = _refined(R_start, _START_DIRECTIONS[k % directions], m, m_desired, A)
        physical = _physical(R, t, m, m_desired, angle_noise)
        if (physical and (cost < best_cost or not any_physical)) or (not any_physical and cost < best_cost):
            best_R, best_t, best_cost = R, t, cost
            any_physical = any_physical or physical
    return True, best_R, best_t, best_cost


@numba.njit(cache=CACHE_KERNELS)
def relative_pose(m, m_desired, K2, A, variance, angle_noise, chi2, has_prior, R_prior, t_prior, cost_prior):
    """The compiled estimate_relative_pose, on the noise model's arrays and scalars and the
    chi2_thresholds for n = len(m). Returns (status, r, t_dir, parallax, residual_px,
    has_fit, R_CW, t_dir of the fit, cost): the fit meaningful only when has_fit."""
    n = m.shape[0]
    zero = np.zeros(3)
    if n < (MIN_TRACKED_POINTS if has_prior else MIN_POINTS):
        return _TOO_FEW_POINTS, zero, zero, 0.0, 0.0, False, np.eye(3), zero, 0.0
    R_rotation, rotation_cost = fit_rotation(m, m_desired, K2, 2)
    significant = variance * chi2[0]  # the translation explains the data better than chance would with a rotation
    found, follows = has_prior, False
    R, t, cost = np.eye(3), zero, 0.0
    if has_prior:
        R, t, cost = _refined(R_prior, t_prior, m, m_desired, A)
        # The tracked fit still explains the views: its cost did not jump, and it is physical.
        if not cost > cost_prior + variance * chi2[1]:
            follows = not rotation_cost - cost > significant or _physical(R, t, m, m_desired, angle_noise)
    if not follows and n >= MIN_POINTS:  # fewer keep the warm start: a restart needs the 8-point solution
        restarted, R_best, t_best, cost_best = _best_restart(
            m, m_desired, A, R_rotation, rotation_cost < np.inf, angle_noise
        )
        if restarted:
            found, R, t, cost = True, R_best, t_best, cost_best
    if found and rotation_cost - cost > significant:
        parallax = signed_parallax(R, t, m, m_desired)[0]
        if parallax < 0.0:  # near the goal, where the depths are noise, the parallax is the better vote
            t, parallax = -t, -parallax
        return _OK, rotation_log(R), t, parallax, math.sqrt(cost / n), True, R, t, cost
    if not found and not rotation_cost <= variance * chi2[2]:
        # No essential matrix, and no rotation explains the views: a rotation seen through a
        # wrong K_hat, whose homography is similar to a rotation.
        G, homography_cost = fit_homography(m, m_desired, K2)
        if homography_cost <= variance * chi2[3] and rotation_like(G):  # the fit's slot holds G
            residual = math.sqrt(homography_cost / (2 * n))
            R_homography = nearest_rotation(G)
            return _HOMOGRAPHY, rotation_log(R_homography), zero, 0.0, residual, False, G, zero, homography_cost
        return _DEGENERATE, zero, zero, 0.0, 0.0, False, R, t, cost
    residual = math.sqrt(rotation_cost / (2 * n))
    return _NO_TRANSLATION, rotation_log(R_rotation), zero, 0.0, residual, found, R, t, cost


@numba.njit(cache=CACHE_KERNELS)
def model_residuals(status, r, R, t, m, m_desired, K2, A) -> np.ndarray:
    """Each point's residual [px] under the pose a fit reports: its Sampson error for
    rotation and translation (status OK, R_CW and t_dir of the fit), its reprojection
    error under the homography R for HOMOGRAPHY, under the rotation exp(r) for a
    rotation only."""
    n = m.shape[0]
    e = np.empty(n)
    if status == _OK:
        _sampson(R, t, _tangent_basis(t), m, m_desired, A, e, np.empty((n, 5)))
        return e
    if status == _HOMOGRAPHY:
        for i in range(n):
            q0, q1, q2 = _turned(R, m_desired, i)  # R m*, R the homography
            if q2 <= 1e-9:
                e[i] = np.inf
                continue
            dx, dy = m[i, 0] - q0 / q2, m[i, 1] - q1 / q2
            e[i] = math.sqrt((K2[0, 0] * dx + K2[0, 1] * dy) ** 2 + (K2[1, 1] * dy) ** 2)
        return e
    r2, J = np.empty(2 * n), np.empty((2 * n, 3))
    if not _reprojection(rotation_exp(r), m, m_desired, K2, r2, J) < np.inf:
        return np.full(n, np.inf)
    for i in range(n):
        e[i] = math.sqrt(r2[2 * i] ** 2 + r2[2 * i + 1] ** 2)
    return e


@numba.njit(cache=CACHE_KERNELS)
def without_one_outlier(m, m_desired, candidates, K2, A, angle_noise, gate):
    """A fit from scratch that one wrong match spoils, done again without each candidate
    point in turn: (found, R_CW, t_dir, consistent). Each leave-one-out fit refines from
    the rotation of the others and spread directions (the 8-point solution would need
    every point); found when the one of lowest cost explains all the others to within
    gate [px] and not the point left out. Some hundred refinements: a cold start only."""
    n = m.shape[0]
    best_cost, best_left, best_R, best_t = np.inf, -1, np.eye(3), np.zeros(3)
    if candidates.sum() <= MIN_TRACKED_POINTS:
        return False, best_R, best_t, candidates
    for left in range(n):
        if not candidates[left]:
            continue
        keep = candidates.copy()
        keep[left] = False
        R_rotation, rotation_cost = fit_rotation(m[keep], m_desired[keep], K2, 2)
        if not rotation_cost < np.inf:
            continue
        for k in range(_START_DIRECTIONS.shape[0]):
            R, t, cost = _refined(R_rotation, _START_DIRECTIONS[k], m[keep], m_desired[keep], A)
            if cost < best_cost and _physical(R, t, m[keep], m_desired[keep], angle_noise):
                best_cost, best_left, best_R, best_t = cost, left, R, t
    if best_left < 0:
        return False, best_R, best_t, candidates
    e = np.empty(n)
    _sampson(best_R, best_t, _tangent_basis(best_t), m, m_desired, A, e, np.empty((n, 5)))
    consistent = candidates & (np.abs(e) <= gate)
    if consistent[best_left] or consistent.sum() < candidates.sum() - 1:
        return False, best_R, best_t, candidates
    return True, best_R, best_t, consistent


def estimate_relative_pose(
    m: np.ndarray,
    m_desired: np.ndarray,
    K_hat: np.ndarray,
    pixel_noise: float = 0.0,
    prior: EssentialFit | None = None,
) -> RelativePose:
    """Estimates r and t_dir from normalised current points m (n, 2) and desired points
    m_desired (n, 2) in correspondence (n >= 8), normalised with the intrinsics K_hat.

    pixel_noise [px] is the standard deviation of the measurement noise the estimate
    assumes (at least NOISE_FLOOR_PX). prior: the previous tick's essential fit moved by
    the commanded twist. The refinement starts from it, and follows it while its cost
    grows by no more than the noise could make it (at RESTART_SIGNIFICANCE) and, where
    the translation is significant, it stays physical (_physical). Otherwise, or without
    a prior, it restarts from the 8-point solution and from spread directions
    (_best_restart), and keeps the physical fit of lowest cost.

    The translation is reported (OK) only when the essential model lowers the cost by
    more than chance would with a pure rotation: the SIGNIFICANCE quantile of
    chi-squared with n + 2 degrees of freedom, the extra parameters of a translation
    direction and a depth per point. Otherwise the rotation-only fit is reported
    (NO_TRANSLATION). A rank-deficient 8-point system with no prior and no rotation that
    fits within the noise is DEGENERATE (coplanar or symmetric points).
    """
    noise = NoiseModel.of(K_hat, pixel_noise)
    m, m_desired = np.ascontiguousarray(m, dtype=float), np.ascontiguousarray(m_desired, dtype=float)
    fit = prior or EssentialFit(np.eye(3), np.zeros(3), 0.0)
    status, r, t_dir, parallax, residual, has_fit, R, t, cost = relative_pose(
        m,
        m_desired,
        noise.K2,
        noise.A,
        noise.variance,
        noise.angle_noise,
        chi2_thresholds(len(m)),
        prior is not None,
        np.ascontiguousarray(fit.R_CW),
        np.ascontiguousarray(fit.t_dir),
        fit.cost,
    )
    essential = EssentialFit(R, t, cost) if has_fit else None
    return RelativePose(EstimateStatus(status), r, t_dir, parallax, residual, essential)


@numba.njit(cache=CACHE_KERNELS)
def image_error(m: np.ndarray, m_desired: np.ndarray, squared: bool = False) -> float:
    """The paper's eq. (2): the mean over points of |m_i - m_i*| (normalised units),
    or of its square when `squared` (the literal reading)."""
    total = 0.0
    for i in range(m.shape[0]):
        dx, dy = m[i, 0] - m_desired[i, 0], m[i, 1] - m_desired[i, 1]
        norm2 = dx * dx + dy * dy
        total += norm2 if squared else math.sqrt(norm2)
    return total / m.shape[0]
