"""Pinhole camera math: projection, normalisation, image regions and point motion.

Frames follow Drake's monogram notation: W is the world frame, which is also the
desired camera frame C*; C is the current camera frame (+z along the optical axis,
+x to the right of the image, +y down). Pixels are (u, v) with the image spanning
[0, width] x [0, height].
"""

import numba
import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core import CACHE_KERNELS

# The functions that run at every control tick are compiled with numba (cached: once
# per machine), so that a tick is a few compiled calls and not dozens of numpy ones.


def project(p_WP: np.ndarray, X_WC: RigidTransform, K: np.ndarray):
    """Projects points p_WP (n, 3) [m] through a camera at X_WC with intrinsics K.

    Returns (pixels (n, 2) [px], depths (n,) [m]); depth is z in the camera frame,
    and pixels of points with depth <= 0 are meaningless.
    """
    return project_matrix34(p_WP, X_WC.GetAsMatrix34(), K)


@numba.njit(cache=CACHE_KERNELS, error_model="numpy")  # a point in the camera plane: inf, not an exception
def project_matrix34(p_WP: np.ndarray, X: np.ndarray, K: np.ndarray):
    """`project` for a camera pose given as X = [R_WC | p_WC] (3, 4)."""
    n = p_WP.shape[0]
    pixels, depths = np.empty((n, 2)), np.empty(n)
    for i in range(n):
        d0, d1, d2 = p_WP[i, 0] - X[0, 3], p_WP[i, 1] - X[1, 3], p_WP[i, 2] - X[2, 3]
        # p_CP = R_CW (p_WP - p_WC): the columns of R_WC dotted with the offset
        x = X[0, 0] * d0 + X[1, 0] * d1 + X[2, 0] * d2
        y = X[0, 1] * d0 + X[1, 1] * d1 + X[2, 1] * d2
        z = X[0, 2] * d0 + X[1, 2] * d1 + X[2, 2] * d2
        w = K[2, 0] * x + K[2, 1] * y + K[2, 2] * z
        pixels[i, 0] = (K[0, 0] * x + K[0, 1] * y + K[0, 2] * z) / w
        pixels[i, 1] = (K[1, 0] * x + K[1, 1] * y + K[1, 2] * z) / w
        depths[i] = z
    return pixels, depths


@numba.njit(cache=CACHE_KERNELS)
def measure(p_WP: np.ndarray, X: np.ndarray, K: np.ndarray, width: float, height: float) -> np.ndarray:
    """The exact measurement (3n) of points p_WP (n, 3) [m] by a camera at X = [R_WC | p_WC]
    (3, 4) with intrinsics K and an image of width x height [px]: the pixels (u, v) of
    every point, then 1 for each point in front of the camera and inside the image, else 0."""
    n = p_WP.shape[0]
    pixels, depths = project_matrix34(p_WP, X, K)
    x = np.empty(3 * n)
    for i in range(n):
        u, v = pixels[i, 0], pixels[i, 1]
        x[2 * i], x[2 * i + 1] = u, v
        x[2 * n + i] = 1.0 if depths[i] > 0 and 0 <= u <= width and 0 <= v <= height else 0.0
    return x


# A measurement as the controller receives it (3n + STAMP): the detections (3n: the
# pixels (u, v) [px] of every point, then 1 for each point seen, else 0), then the
# frame's exposure time [s] and whether it arrived at this tick (1; 0: no new frame, and
# the rest is not a frame).
STAMP = 2


@numba.njit(cache=CACHE_KERNELS)
def split_measurement(x: np.ndarray):
    """Detections (3n) or a measurement (3n + STAMP) as (pixels (n, 2) [px], visible (n,) bool)."""
    n = x.shape[0] // 3
    return x[: 2 * n].reshape(n, 2), x[2 * n : 3 * n] > 0.5


@numba.njit(cache=CACHE_KERNELS)
def frame_stamp(x: np.ndarray):
    """(exposure time [s], arrived) of a measurement (3n + STAMP)."""
    n = x.shape[0] // 3
    return x[3 * n], x[3 * n + 1] > 0.5


def stamped(detections: np.ndarray, exposure: float, arrived: bool = True) -> np.ndarray:
    """The measurement (3n + STAMP) of detections (3n) exposed at `exposure` [s]."""
    return np.concatenate((detections, (exposure, 1.0 if arrived else 0.0)))


@numba.njit(cache=CACHE_KERNELS, error_model="numpy")
def project_poses(p_WP: np.ndarray, R_WC: np.ndarray, p_WC: np.ndarray, K: np.ndarray):
    """`project` for N camera poses at once, with its arithmetic: rotations R_WC (N, 3, 3)
    and positions p_WC (N, 3) [m]. Returns (pixels (N, n, 2) [px], depths (N, n) [m])."""
    pixels, depths = np.empty((R_WC.shape[0], p_WP.shape[0], 2)), np.empty((R_WC.shape[0], p_WP.shape[0]))
    X = np.empty((3, 4))
    for k in range(R_WC.shape[0]):
        X[:, :3], X[:, 3] = R_WC[k], p_WC[k]
        pixels[k], depths[k] = project_matrix34(p_WP, X, K)
    return pixels, depths


def normalize(pixels: np.ndarray, K_inv: np.ndarray) -> np.ndarray:
    """Returns the normalised image coordinates (x, y) (n, 2) of pixels (n, 2).

    K_inv is the inverse of an intrinsics matrix whose last row is [0, 0, 1].
    """
    return pixels @ K_inv[:2, :2].T + K_inv[:2, 2]


@numba.njit(cache=CACHE_KERNELS)
def normalize_visible(pixels: np.ndarray, visible: np.ndarray, K_inv: np.ndarray) -> np.ndarray:
    """`normalize` for the visible pixels only (visible (n,) bool), in their order."""
    m = np.empty((visible.sum(), 2))
    k = 0
    for i in range(pixels.shape[0]):
        if visible[i]:
            u, v = pixels[i, 0], pixels[i, 1]
            m[k, 0] = K_inv[0, 0] * u + K_inv[0, 1] * v + K_inv[0, 2]
            m[k, 1] = K_inv[1, 0] * u + K_inv[1, 1] * v + K_inv[1, 2]
            k += 1
    return m


@numba.njit(cache=CACHE_KERNELS)
def border_distance(pixels: np.ndarray, width: float, height: float) -> np.ndarray:
    """Distance [px] of each pixel (n, 2) to the nearest image side; negative outside."""
    u, v = pixels[:, 0], pixels[:, 1]
    return np.minimum(np.minimum(u, width - u), np.minimum(v, height - v))


@numba.njit(cache=CACHE_KERNELS)
def point_velocity_rotation(m: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Velocity (n, 2) of normalised points m (n, 2) under a camera angular velocity omega.

    The rotational part of the interaction matrix: it does not depend on depth.
    """
    velocity = np.empty_like(m)
    for i in range(m.shape[0]):
        x, y = m[i, 0], m[i, 1]
        velocity[i, 0] = x * y * omega[0] - (1.0 + x * x) * omega[1] + y * omega[2]
        velocity[i, 1] = (1.0 + y * y) * omega[0] - x * y * omega[1] - x * omega[2]
    return velocity


@numba.njit(cache=CACHE_KERNELS)
def point_velocity_translation(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Velocity (n, 2) of normalised points m (n, 2) times their depth, under a camera
    linear velocity v: the true velocity is this divided by each point's depth Z > 0,
    so its direction is known without depth."""
    velocity = np.empty_like(m)
    for i in range(m.shape[0]):
        velocity[i, 0] = m[i, 0] * v[2] - v[0]
        velocity[i, 1] = m[i, 1] * v[2] - v[1]
    return velocity


@numba.njit(cache=CACHE_KERNELS)
def interaction_matrix(m: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """Stacked interaction matrix (2n, 6) of normalised points m (n, 2) at depths (n,) [m].

    Columns follow the twist order [omega; v] (camera frame), so that
    d/dt m.ravel() = L @ [omega; v].
    """
    x, y = m[:, 0], m[:, 1]
    inv_z = 1.0 / depths
    L = np.zeros((2 * len(m), 6))
    L[0::2, 0] = x * y
    L[0::2, 1] = -(1.0 + x * x)
    L[0::2, 2] = y
    L[0::2, 3] = -inv_z
    L[0::2, 5] = x * inv_z
    L[1::2, 0] = 1.0 + y * y
    L[1::2, 1] = -x * y
    L[1::2, 2] = -x
    L[1::2, 4] = -inv_z
    L[1::2, 5] = y * inv_z
    return L
