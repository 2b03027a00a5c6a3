"""Rotation matrices and their exponential coordinates: the compiled kernels of the
per-tick math, and the conversion to Drake's RotationMatrix for everything else."""

import math

import numba
import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from drake_vs.core import CACHE_KERNELS


@numba.njit(cache=CACHE_KERNELS)
def rotation_exp(w: np.ndarray) -> np.ndarray:
    """R = exp([w]x) (3, 3) for exponential coordinates w (3,) [rad] (Rodrigues)."""
    angle = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if angle < 1e-8:  # the series to second order; the closed form cancels badly here
        a, b = 1.0 - angle * angle / 6.0, 0.5 - angle * angle / 24.0
    else:
        a, b = np.sin(angle) / angle, (1.0 - np.cos(angle)) / (angle * angle)
    x, y, z = w[0], w[1], w[2]
    return np.array(
        [
            [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
        ]
    )


POLAR_ITERATIONS = 30  # Newton steps of nearest_rotation before it falls back to the SVD


@numba.njit(cache=CACHE_KERNELS)
def nearest_rotation(H: np.ndarray) -> np.ndarray:
    """The rotation R (3, 3) maximising trace(R^T H) for a (3, 3) matrix H (Kabsch): U
    diag(1, 1, det(U V^T)) V^T of H = U S V^T. For det(H) > 0 this is the orthogonal
    polar factor of H, found by Newton's scaled iteration X <- (g X + X^-T / g) / 2 in a
    few flops (an SVD costs ten times more at this size); otherwise, or should Newton
    not converge, from the SVD."""
    det = _det3(H)
    if det > 0.0:
        X = H.copy()
        for _ in range(POLAR_ITERATIONS):
            d = _det3(X)
            # X^-T = cofactor(X) / det(X)
            C = np.empty((3, 3))
            for i in range(3):
                for j in range(3):
                    i1, i2, j1, j2 = (i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3
                    C[i, j] = (X[i1, j1] * X[i2, j2] - X[i1, j2] * X[i2, j1]) / d
            g = math.sqrt(math.sqrt(np.sum(C * C) / np.sum(X * X)))
            X_new = 0.5 * (g * X + C / g)
            change = np.sum((X_new - X) ** 2)
            X = X_new
            if change <= 1e-28:
                return X
    U, _, Vt = np.linalg.svd(H)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        U[:, 2] = -U[:, 2]
    return U @ Vt


@numba.njit(cache=CACHE_KERNELS)
def product_3x3(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for 3 x 3 matrices, in loops: numba's @ calls BLAS, which at this size costs
    several times the arithmetic."""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@numba.njit(cache=CACHE_KERNELS)
def _det3(A: np.ndarray) -> float:
    return (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )


@numba.njit(cache=CACHE_KERNELS)
def rotation_log(R: np.ndarray) -> np.ndarray:
    """Exponential coordinates w (3,) [rad], |w| <= pi, of a rotation matrix R (3, 3)."""
    s = 0.5 * np.array((R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]))  # sin(angle) axis
    sin_angle = np.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    cos_angle = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    angle = np.arctan2(sin_angle, cos_angle)
    if cos_angle > -0.9:  # away from pi, the skew part gives the axis accurately
        return s * (angle / sin_angle) if sin_angle > 1e-15 else s
    # Near pi: the axis from the symmetric part, R + R^T = 2 cos I + 2 (1 - cos) a a^T,
    # its sign from the skew part.
    S = 0.5 * (R + R.T) - cos_angle * np.eye(3)
    i = np.argmax(np.array((S[0, 0], S[1, 1], S[2, 2])))
    axis = S[i] / np.sqrt(S[i, i] * (1.0 - cos_angle))
    if axis @ s < 0.0:
        axis = -axis
    return angle * axis


def rotation_angles(R: np.ndarray) -> np.ndarray:
    """The rotation angle [rad] in [0, pi] of each rotation matrix in R (..., 3, 3),
    accurate near 0 and near pi."""
    skew = np.stack((R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]), axis=-1)
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), 0.5 * (trace - 1.0))


def rotation_from_exponential(theta) -> RotationMatrix:
    """R = exp([theta]x) as Drake's RotationMatrix, for exponential coordinates theta (3,) [rad]."""
    x, y, z = (float(c) for c in theta)
    angle = math.sqrt(x * x + y * y + z * z)
    return RotationMatrix(AngleAxis(angle, np.array((x, y, z)) / angle)) if angle > 0.0 else RotationMatrix()
