"""Bringing a frame forward: where the camera has moved since a frame's exposure, under the
twists it was commanded, and where each point then lies in the image.

A twist [omega; v] (frame C) [rad/s; m/s] is held for a control period, so the camera's
motion over several periods is the product of the exponentials of the twists, in order
(core.motion). A point seen at normalised m with depth Z at the exposure lies at
Z (m, 1) in that camera's frame: its place after the motion needs Z for the
translation only, the rotation moves it exactly. The depths come from the desired view:
the points p_WP = Z* (m*, 1), with the desired depths Z* the controller knows (as IBVS
does), and a rotation R_CW fix the translation with its scale, t, in least squares over
the views (depths_from_pose).
"""

import math

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.motion import moved_matrix34


@numba.njit(cache=CACHE_KERNELS)
def camera_motion(twists: np.ndarray, period: float) -> np.ndarray:
    """X = [R | p] (3, 4): the pose of the camera after holding twists (k, 6), oldest
    first, for a period each, in the frame it started in."""
    X = np.zeros((3, 4))
    X[0, 0] = X[1, 1] = X[2, 2] = 1.0
    for j in range(twists.shape[0]):
        X = moved_matrix34(X, np.ascontiguousarray(twists[j]), period)
    return X


@numba.njit(cache=CACHE_KERNELS)
def move_points(pixels: np.ndarray, depths: np.ndarray, X: np.ndarray, K_hat: np.ndarray, K_hat_inv: np.ndarray):
    """(pixels (n, 2) [px], depths (n,) [m]) of points seen at `pixels` with depths (n,)
    [m], after the camera moved by X = [R | p] (its new pose in the old frame):
    K_hat (R^T (Z (m, 1) - p)), with m the normalised point through K_hat, and the third
    component of R^T (Z (m, 1) - p). A depth that is not positive and finite moves the
    point by the rotation alone (a point at infinity), its new depth unknown (nan)."""
    n = pixels.shape[0]
    moved = np.empty((n, 2))
    moved_depths = np.full(n, np.nan)
    for i in range(n):
        u, v = pixels[i, 0], pixels[i, 1]
        x = K_hat_inv[0, 0] * u + K_hat_inv[0, 1] * v + K_hat_inv[0, 2]
        y = K_hat_inv[1, 0] * u + K_hat_inv[1, 1] * v + K_hat_inv[1, 2]
        Z = depths[i]
        if Z > 0.0 and Z < np.inf:
            q0, q1, q2 = Z * x - X[0, 3], Z * y - X[1, 3], Z - X[2, 3]
        else:
            q0, q1, q2 = x, y, 1.0
        c0 = X[0, 0] * q0 + X[1, 0] * q1 + X[2, 0] * q2  # R^T q
        c1 = X[0, 1] * q0 + X[1, 1] * q1 + X[2, 1] * q2
        c2 = X[0, 2] * q0 + X[1, 2] * q1 + X[2, 2] * q2
        if Z > 0.0 and Z < np.inf:
            moved_depths[i] = c2
        if c2 <= 1e-9:  # behind the camera: no pixel; it stays where it was
            moved[i, 0], moved[i, 1] = u, v
            continue
        xn, yn = c0 / c2, c1 / c2
        moved[i, 0] = K_hat[0, 0] * xn + K_hat[0, 1] * yn + K_hat[0, 2]
        moved[i, 1] = K_hat[1, 1] * yn + K_hat[1, 2]
    return moved, moved_depths


@numba.njit(cache=CACHE_KERNELS)
def depths_from_pose(m: np.ndarray, m_desired: np.ndarray, depths_desired: np.ndarray, R_CW: np.ndarray):
    """(t (3), depths (n,)) [m]: the translation t = p_CW with its scale, and each point's
    depth in the current view, from the current and desired normalised points m,
    m_desired (n, 2), the desired depths (n,) and R_CW. The points p_WP = Z* (m*, 1) put
    in frame C by R_CW and t must lie on the rays m: (m, 1) x (R_CW p_WP + t) = 0, which
    is linear in t (least squares over the n points). Depths are nan where the system is
    singular (fewer than two rays, or all of them parallel)."""
    n = m.shape[0]
    H = np.zeros((3, 3))
    g = np.zeros(3)
    q = np.empty((n, 3))
    for i in range(n):
        Zd, xd, yd = depths_desired[i], m_desired[i, 0], m_desired[i, 1]
        for k in range(3):
            q[i, k] = Zd * (R_CW[k, 0] * xd + R_CW[k, 1] * yd + R_CW[k, 2])
        # With a = (m, 1), the residual is [a]x (q + t), and [a]x^T [a]x = |a|^2 I - a a^T.
        a = (m[i, 0], m[i, 1], 1.0)
        aa = a[0] * a[0] + a[1] * a[1] + 1.0
        aq = a[0] * q[i, 0] + a[1] * q[i, 1] + q[i, 2]
        for r in range(3):
            for c in range(3):
                H[r, c] += (aa if r == c else 0.0) - a[r] * a[c]
            g[r] -= aa * q[i, r] - a[r] * aq
    depths = np.full(n, np.nan)
    scale = max(H[0, 0], H[1, 1], H[2, 2])
    if n < 2 or not abs(np.linalg.det(H)) > 1e-12 * scale**3:
        return np.zeros(3), depths
    t = np.linalg.solve(H, g)
    for i in range(n):
        depths[i] = q[i, 2] + t[2]
    return t, depths


@numba.njit(cache=CACHE_KERNELS)
def forward_pose(R_CW: np.ndarray, t: np.ndarray, X: np.ndarray):
    """(R_CW, t) of the desired frame in the camera after it moved by X = [R | p] (its new
    pose in the old frame): R^T R_CW and R^T (t - p)."""
    R, p = X[:, :3], X[:, 3]
    return np.ascontiguousarray(R.T) @ R_CW, np.ascontiguousarray(R.T) @ (t - p)


@numba.njit(cache=CACHE_KERNELS)
def unit(v: np.ndarray) -> np.ndarray:
    """v / |v|, or zeros for a zero vector."""
    norm = math.sqrt(v @ v)
    return v / norm if norm > 0.0 else np.zeros(3)


@numba.njit(cache=CACHE_KERNELS)
def reproject(R_CW: np.ndarray, t: np.ndarray, m_desired: np.ndarray, depths_desired: np.ndarray, K_hat: np.ndarray):
    """(pixels (n, 2) [px], depths (n,) [m]) of the desired view's points p_WP = Z* (m*, 1)
    seen from the pose (R_CW, t = p_CW): K_hat's projection of R_CW p_WP + t (nan pixels
    for a point behind the camera)."""
    n = m_desired.shape[0]
    pixels, depths = np.full((n, 2), np.nan), np.empty(n)
    for i in range(n):
        Zd, xd, yd = depths_desired[i], m_desired[i, 0], m_desired[i, 1]
        c0 = Zd * (R_CW[0, 0] * xd + R_CW[0, 1] * yd + R_CW[0, 2]) + t[0]
        c1 = Zd * (R_CW[1, 0] * xd + R_CW[1, 1] * yd + R_CW[1, 2]) + t[1]
        c2 = Zd * (R_CW[2, 0] * xd + R_CW[2, 1] * yd + R_CW[2, 2]) + t[2]
        depths[i] = c2
        if c2 > 1e-9:
            xn, yn = c0 / c2, c1 / c2
            pixels[i, 0] = K_hat[0, 0] * xn + K_hat[0, 1] * yn + K_hat[0, 2]
            pixels[i, 1] = K_hat[1, 1] * yn + K_hat[1, 2]
    return pixels, depths


@numba.njit(cache=CACHE_KERNELS)
def ahead(pixels, depths, twist, max_acceleration, K_hat, K_hat_inv):
    """The pixels (n, 2) [px] of points at `pixels` with `depths` (n,) [m] where the
    camera's twist [omega; v] (frame C), blended to rest at max_acceleration [rad/s^2,
    m/s^2] (motion.rate_limited), will have carried them: half the blend's time at that
    twist. The pixels themselves without a bound (infinite) or at rest."""
    twist = np.ascontiguousarray(twist)
    blend = max(norm3(twist[:3]) / max_acceleration[0], norm3(twist[3:]) / max_acceleration[1])
    if blend == 0.0:
        return pixels
    return move_points(pixels, depths, camera_motion(twist.reshape(1, 6), 0.5 * blend), K_hat, K_hat_inv)[0]


@numba.njit(cache=CACHE_KERNELS)
def norm3(x) -> float:
    return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
