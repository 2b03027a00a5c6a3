"""Pinhole camera math: projection, normalisation, image regions and point motion.

Frames follow Drake's monogram notation: W is the world frame, which is also the
desired camera frame C*; C is the current camera frame (+z along the optical axis,
+x to the right of the image, +y down). Pixels are (u, v) with the image spanning
[0, width] x [0, height].
"""

import numpy as np
from pydrake.math import RigidTransform


def project(p_WP: np.ndarray, X_WC: RigidTransform, K: np.ndarray):
    """Projects points p_WP (n, 3) [m] through a camera at X_WC with intrinsics K.

    Returns (pixels (n, 2) [px], depths (n,) [m]); depth is z in the camera frame,
    and pixels of points with depth <= 0 are meaningless.
    """
    X = X_WC.GetAsMatrix34()  # [R_WC | p_WC]
    p_CP = (p_WP - X[:, 3]) @ X[:, :3]  # rows: R_CW (p_WP - p_WC)
    uvw = p_CP @ K.T
    return uvw[:, :2] / uvw[:, 2:3], p_CP[:, 2]


def project_poses(p_WP: np.ndarray, R_WC: np.ndarray, p_WC: np.ndarray, K: np.ndarray):
    """`project` for N camera poses at once: rotations R_WC (N, 3, 3) and positions p_WC
    (N, 3) [m]. Returns (pixels (N, n, 2) [px], depths (N, n) [m])."""
    p_CP = np.einsum("nk,tkj->tnj", p_WP, R_WC) - np.einsum("tk,tkj->tj", p_WC, R_WC)[:, None, :]
    uvw = p_CP @ K.T
    return uvw[..., :2] / uvw[..., 2:3], p_CP[..., 2]


def normalize(pixels: np.ndarray, K_inv: np.ndarray) -> np.ndarray:
    """Returns the normalised image coordinates (x, y) (n, 2) of pixels (n, 2).

    K_inv is the inverse of an intrinsics matrix whose last row is [0, 0, 1].
    """
    return pixels @ K_inv[:2, :2].T + K_inv[:2, 2]


def border_distance(pixels: np.ndarray, width: float, height: float) -> np.ndarray:
    """Distance [px] of each pixel (n, 2) to the nearest image side; negative outside."""
    u, v = pixels[:, 0], pixels[:, 1]
    return np.minimum(np.minimum(u, width - u), np.minimum(v, height - v))


def point_velocity_rotation(m: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Velocity (n, 2) of normalised points m (n, 2) under a camera angular velocity omega.

    The rotational part of the interaction matrix: it does not depend on depth.
    """
    x, y = m[:, 0], m[:, 1]
    wx, wy, wz = omega
    return np.column_stack((x * y * wx - (1.0 + x * x) * wy + y * wz, (1.0 + y * y) * wx - x * y * wy - x * wz))


def point_velocity_translation(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Velocity (n, 2) of normalised points m (n, 2) times their depth, under a camera
    linear velocity v: the true velocity is this divided by each point's depth Z > 0,
    so its direction is known without depth."""
    return np.column_stack((m[:, 0] * v[2] - v[0], m[:, 1] * v[2] - v[1]))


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
