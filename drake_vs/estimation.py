"""Relative pose from point correspondences: the normalised 8-point algorithm.

The current camera C sees point P at p_CP = R_CW p_WP + t, where W is the desired
camera frame and t = p_CW (the desired camera centre in current camera coordinates).
With m and m* the normalised image points of P in C and W, the epipolar constraint is
m^T E m* = 0 with E = [t]x R_CW. Only the direction of t is observable.
"""

import enum
from dataclasses import dataclass

import numpy as np
from pydrake.math import RotationMatrix
from scipy.linalg import lapack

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
_W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _svd(A: np.ndarray):
    """Thin SVD (U, s, Vt) through LAPACK's dgesdd (numpy's wrapper costs ~10x more here)."""
    U, s, Vt, info = lapack.dgesdd(A, compute_uv=1, full_matrices=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"dgesdd failed with info={info}")
    return U, s, Vt


def _hartley(m: np.ndarray):
    """Hartley's normalisation: (T, T m) with the centroid at the origin and mean
    distance sqrt(2)."""
    centroid = m.sum(axis=0) / len(m)
    d = m - centroid
    scale = np.sqrt(2.0) * len(m) / np.sqrt((d * d).sum(axis=1)).sum()
    T = np.array([[scale, 0.0, -scale * centroid[0]], [0.0, scale, -scale * centroid[1]], [0.0, 0.0, 1.0]])
    return T, scale * d


def _axis_angle(R: RotationMatrix) -> np.ndarray:
    angle_axis = R.ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


def _homogeneous(m: np.ndarray) -> np.ndarray:
    return np.column_stack((m, np.ones(len(m))))


def _det(M: np.ndarray) -> float:
    """Determinant of a 3x3 matrix (numpy's general routine costs ~10x more here)."""
    a, b, c, d, e, f, g, h, i = M.ravel().tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def essential_matrix(m: np.ndarray, m_desired: np.ndarray, rank_tolerance: float):
    """Least-squares E with m^T E m* = 0 on the essential manifold (singular values 1, 1, 0).

    Returns (U, Vt) of E = U diag(1, 1, 0) Vt with det U = det Vt = 1, or None when
    the linear system has a null space of more than one dimension (its eighth singular
    value is below rank_tolerance times the largest).
    """
    T, mn = _hartley(m)
    T_desired, mn_desired = _hartley(m_desired)
    # Row i is kron(x_i, x_i*), padded to 9 rows so that the thin SVD spans the null space.
    A = (_homogeneous(mn)[:, :, None] * _homogeneous(mn_desired)[:, None, :]).reshape(-1, 9)
    if len(A) < 9:
        A = np.concatenate((A, np.zeros((9 - len(A), 9))))
    _, s, Vt = _svd(A)
    if s[7] < rank_tolerance * s[0]:
        return None
    U, _, Vt = _svd(T.T @ Vt[8].reshape(3, 3) @ T_desired)
    if _det(U) < 0:
        U = -U
    if _det(Vt) < 0:
        Vt = -Vt
    return U, Vt


def decompose_essential(U: np.ndarray, Vt: np.ndarray, m: np.ndarray, m_desired: np.ndarray):
    """Picks, among the four (R_CW, t_dir) factors of E = U diag(1, 1, 0) Vt, the one
    that puts the most points in front of both cameras (cheirality)."""
    t = U[:, 2]
    rotations = np.stack((U @ _W @ Vt, U @ _W.T @ Vt))
    y = rotations @ _homogeneous(m_desired).T  # (2, 3, n): R m* for both rotations
    x0, x1 = m[:, 0], m[:, 1]
    # Z m = Z* R m* + t: the first two rows of m x (Z* R m* + t) = 0, with m = (x0, x1, 1),
    # give a Z* = b; then Z = Z* (R m*)_z + t_z. Signs are taken after scaling by |a|^2 > 0.
    a0 = y[:, 2] * x0 - y[:, 0]
    a1 = y[:, 2] * x1 - y[:, 1]
    depth_desired = a0 * (t[0] - t[2] * x0) + a1 * (t[1] - t[2] * x1)
    depth = depth_desired * y[:, 2] + t[2] * (a0 * a0 + a1 * a1)
    in_front = np.stack(
        (((depth_desired > 0) & (depth > 0)).sum(axis=1), ((depth_desired < 0) & (depth < 0)).sum(axis=1))
    )
    sign_index, rotation_index = np.unravel_index(np.argmax(in_front), in_front.shape)
    return rotations[rotation_index], (1.0 - 2.0 * sign_index) * t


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
    H = _svd(A)[2][8].reshape(3, 3)
    transferred = x_desired @ H.T
    if np.any(np.abs(transferred[:, 2]) < 1e-12):
        return None
    if np.max(np.abs(transferred[:, :2] / transferred[:, 2:3] - m)) > tolerance:
        return None
    H = H / np.cbrt(_det(H))
    if np.max(np.abs(_svd(H)[1] - 1.0)) > tolerance:
        return None
    return RotationMatrix.ProjectToRotationMatrix(H)


def estimate_relative_pose(
    m: np.ndarray,
    m_desired: np.ndarray,
    rank_tolerance: float = 1e-8,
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
    factors = essential_matrix(m, m_desired, rank_tolerance)
    if factors is None:
        R_CW = rotation_from_homography(m, m_desired, homography_tolerance)
        if R_CW is None:
            return RelativePose(EstimateStatus.DEGENERATE, _ZERO, _ZERO)
        return RelativePose(EstimateStatus.NO_TRANSLATION, _axis_angle(R_CW), _ZERO)
    R_CW, t_dir = decompose_essential(*factors, m, m_desired)
    return RelativePose(EstimateStatus.OK, _axis_angle(RotationMatrix(R_CW)), t_dir)


def image_error(m: np.ndarray, m_desired: np.ndarray, squared: bool = False) -> float:
    """The paper's eq. (2): the mean over points of |m_i - m_i*| (normalised units),
    or of its square when `squared` (the literal reading)."""
    d = m - m_desired
    norms2 = (d * d).sum(axis=1)
    return float(np.mean(norms2 if squared else np.sqrt(norms2)))
