"""Relative pose from point correspondences: the normalised 8-point algorithm.

The current camera C sees point P at p_CP = R_CW p_WP + t, where W is the desired
camera frame and t = p_CW (the desired camera centre in current camera coordinates).
With m and m* the normalised image points of P in C and W, the epipolar constraint is
m^T E m* = 0 with E = [t]x R_CW. Only the direction of t is observable.
"""

import enum
from dataclasses import dataclass

import numba
import numpy as np
from pydrake.math import RotationMatrix

MIN_POINTS = 8


class EstimateStatus(enum.IntEnum):
    """What the estimator could tell from the correspondences."""

    OK = 0  # r and t_dir are estimated
    NO_TRANSLATION = 1  # the views differ by a rotation only (t ~ 0): t_dir is zero
    DEGENERATE = 2  # the points do not determine the pose (coplanar, symmetric, ...)
    TOO_FEW_POINTS = 3  # fewer than MIN_POINTS correspondences


@dataclass(frozen=True)
class RelativePose:
    """Estimated displacement of the current camera C from the desired one W.

    r: axis-angle [rad] of R_CW (the rotation from current to desired); t_dir: unit
    vector along t = p_CW in frame C. Both are zero unless `status` says otherwise.
    """

    status: EstimateStatus
    r: np.ndarray
    t_dir: np.ndarray


_ZERO = np.zeros(3)


def _axis_angle(R: RotationMatrix) -> np.ndarray:
    angle_axis = R.ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def _homogeneous(m: np.ndarray) -> np.ndarray:
    return np.column_stack((m, np.ones(len(m))))


# The next three functions run at every control tick. They are compiled with numba:
# with numpy, whose per-call overhead dominates on 3x3 and 9x9 matrices, they cost
# about 80 us per tick here; compiled, about 15 us (python -m drake_vs.bench).


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def decompose_essential(U: np.ndarray, Vt: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """Picks, among the four (R_CW, t_dir) factors of E = U diag(1, 1, 0) Vt, the one
    that puts the most points in front of both cameras (cheirality)."""
    t = np.ascontiguousarray(U[:, 2])
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    best_count, best_R, best_sign = -1, np.eye(3), 1.0
    for R in (U @ W @ Vt, U @ np.ascontiguousarray(W.T) @ Vt):
        in_front, behind = 0, 0
        for i in range(m.shape[0]):
            x0, x1 = m[i, 0], m[i, 1]
            # y = R m*, and Z m = Z* y + t. With m = (x0, x1, 1), the first two rows of
            # m x (Z* y + t) = 0 read a Z* = b, and Z = Z* y_z + t_z. Both depths are
            # computed times |a|^2 > 0, which keeps their signs.
            y0 = R[0, 0] * m_desired[i, 0] + R[0, 1] * m_desired[i, 1] + R[0, 2]
            y1 = R[1, 0] * m_desired[i, 0] + R[1, 1] * m_desired[i, 1] + R[1, 2]
            y2 = R[2, 0] * m_desired[i, 0] + R[2, 1] * m_desired[i, 1] + R[2, 2]
            a0 = y2 * x0 - y0
            a1 = y2 * x1 - y1
            depth_desired = a0 * (t[0] - t[2] * x0) + a1 * (t[1] - t[2] * x1)
            depth = depth_desired * y2 + t[2] * (a0 * a0 + a1 * a1)
            if depth_desired > 0 and depth > 0:
                in_front += 1
            elif depth_desired < 0 and depth < 0:
                behind += 1  # in front of both cameras for -t
        if in_front > best_count:
            best_count, best_R, best_sign = in_front, R, 1.0
        if behind > best_count:
            best_count, best_R, best_sign = behind, R, -1.0
    return best_R, best_sign * t


def rotation_from_homography(m: np.ndarray, m_desired: np.ndarray, tolerance: float):
    """R_CW when the views are related by a rotation, m ~ R_CW m*, else None.

    Fits the homography m ~ H m* (DLT) and accepts it when its largest transfer error
    (normalised image units) and the distance of H / det(H)^(1/3) from a rotation
    (its singular values from 1) are both below tolerance. A plane seen from two
    centres is related by a homography too, but not by a rotation.
    """
    x_desired = _homogeneous(m_desired)
    n = len(m)
    A = np.zeros((2 * n, 9))
    A[0::2, 0:3] = x_desired
    A[0::2, 6:9] = -m[:, 0:1] * x_desired
    A[1::2, 3:6] = x_desired
    A[1::2, 6:9] = -m[:, 1:2] * x_desired
    H = np.linalg.svd(A)[2][8].reshape(3, 3)
    transferred = x_desired @ H.T
    if np.any(np.abs(transferred[:, 2]) < 1e-12):
        return None
    if np.max(np.abs(transferred[:, :2] / transferred[:, 2:3] - m)) > tolerance:
        return None
    H = H / np.cbrt(np.linalg.det(H))
    if np.max(np.abs(np.linalg.svd(H, compute_uv=False) - 1.0)) > tolerance:
        return None
    return RotationMatrix.ProjectToRotationMatrix(H)


def estimate_relative_pose(
    m: np.ndarray,
    m_desired: np.ndarray,
    rank_tolerance: float = 1e-12,
    homography_tolerance: float = 1e-6,
) -> RelativePose:
    """Estimates r and t_dir from normalised current points m (n, 2) and desired
    points m_desired (n, 2) in correspondence (n >= 8).

    The 8-point algorithm with Hartley normalisation, projected onto the essential
    manifold and disambiguated by cheirality. A rank-deficient system is either a pure
    rotation (the views are related by a rotation homography: NO_TRANSLATION, r still
    estimated) or a degenerate configuration (DEGENERATE, nothing estimated). With
    intrinsics errors a pure rotation is not recognised and reports DEGENERATE.
    """
    if len(m) < MIN_POINTS:
        return RelativePose(EstimateStatus.TOO_FEW_POINTS, _ZERO, _ZERO)
    full_rank, U, Vt = essential_matrix(m, m_desired, rank_tolerance)
    if not full_rank:
        R_CW = rotation_from_homography(m, m_desired, homography_tolerance)
        if R_CW is None:
            return RelativePose(EstimateStatus.DEGENERATE, _ZERO, _ZERO)
        return RelativePose(EstimateStatus.NO_TRANSLATION, _axis_angle(R_CW), _ZERO)
    R_CW, t_dir = decompose_essential(U, Vt, m, m_desired)
    return RelativePose(EstimateStatus.OK, _axis_angle(RotationMatrix(R_CW)), t_dir)


def image_error(m: np.ndarray, m_desired: np.ndarray, squared: bool = False) -> float:
    """The paper's eq. (2): the mean over points of |m_i - m_i*| (normalised units),
    or of its square when `squared` (the literal reading)."""
    d = m - m_desired
    norms2 = (d * d).sum(axis=1)
    return float((norms2 if squared else np.sqrt(norms2)).sum()) / len(d)
