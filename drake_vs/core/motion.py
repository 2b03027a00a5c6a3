"""Exact rigid motion under a constant body twist."""

import math

import numba
import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.rotation import rotation_exp, rotation_log


def integrate_body_twist(X_WC: RigidTransform, twist_C: np.ndarray, dt: float) -> RigidTransform:
    """The pose X_WC after holding the body twist [omega; v] (frame C) [rad/s; m/s]
    for dt [s]: X_WC exp(dt [twist]), the exponential of SE(3) in closed form."""
    X = moved_matrix34(X_WC.GetAsMatrix34(), np.asarray(twist_C, dtype=float), float(dt))
    return RigidTransform(X)


@numba.njit(cache=CACHE_KERNELS)
def moved_matrix34(X: np.ndarray, twist_C: np.ndarray, dt: float) -> np.ndarray:
    """integrate_body_twist for a pose given as X = [R_WC | p_WC] (3, 4).

    With phi = dt omega, a = |phi| and rho = dt v, the rotation is exp([phi]x) and the
    translation V rho = rho + (1 - cos a)/a^2 phi x rho + (a - sin a)/a^3 phi x (phi x rho).
    """
    px, py, pz = dt * twist_C[0], dt * twist_C[1], dt * twist_C[2]
    rx, ry, rz = dt * twist_C[3], dt * twist_C[4], dt * twist_C[5]
    angle = math.sqrt(px * px + py * py + pz * pz)
    if angle < 1e-6:  # the series of both coefficients; the closed forms cancel badly here
        c1, c2 = 0.5 - angle * angle / 24.0, 1.0 / 6.0 - angle * angle / 120.0
    else:
        c1 = (1.0 - math.cos(angle)) / angle**2
        c2 = (angle - math.sin(angle)) / angle**3
    # phi x rho, then phi x (phi x rho)
    ax, ay, az = py * rz - pz * ry, pz * rx - px * rz, px * ry - py * rx
    bx, by, bz = py * az - pz * ay, pz * ax - px * az, px * ay - py * ax
    p = (rx + c1 * ax + c2 * bx, ry + c1 * ay + c2 * by, rz + c1 * az + c2 * bz)
    R = rotation_exp(np.array((px, py, pz)))
    moved = np.empty((3, 4))
    for i in range(3):
        for j in range(3):
            moved[i, j] = X[i, 0] * R[0, j] + X[i, 1] * R[1, j] + X[i, 2] * R[2, j]
        moved[i, 3] = X[i, 0] * p[0] + X[i, 1] * p[1] + X[i, 2] * p[2] + X[i, 3]
    return moved


@numba.njit(cache=CACHE_KERNELS)
def body_twist(X_start: np.ndarray, X_end: np.ndarray, dt: float) -> np.ndarray:
    """The constant body twist [omega; v] (frame C) [rad/s; m/s] that moves the pose X_start
    to X_end ([R_WC | p_WC], (3, 4)) in dt [s]: the inverse of moved_matrix34, the log
    of SE(3) in closed form, |omega dt| < pi."""
    R = np.ascontiguousarray(X_start[:, :3].T) @ np.ascontiguousarray(X_end[:, :3])
    p = np.ascontiguousarray(X_start[:, :3].T) @ (X_end[:, 3] - X_start[:, 3])
    phi = rotation_log(R)
    angle = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    # V^-1 = I - [phi]x / 2 + c [phi]x^2, c = (1 - a sin a / (2 (1 - cos a))) / a^2
    if angle < 1e-2:  # its series: the closed form cancels badly here
        c = 1.0 / 12.0 + angle**2 / 720.0 + angle**4 / 30240.0
    else:
        c = (1.0 - angle * math.sin(angle) / (2.0 * (1.0 - math.cos(angle)))) / angle**2
    a = np.cross(phi, p)
    rho = p - 0.5 * a + c * np.cross(phi, a)
    twist = np.empty(6)
    twist[:3], twist[3:] = phi / dt, rho / dt
    return twist


@numba.njit(cache=CACHE_KERNELS)
def rate_limited(twist: np.ndarray, previous: np.ndarray, max_rotation: float, max_translation: float, dt: float):
    """The twist [omega; v] moved from `previous` toward `twist` by at most max_rotation
    [rad/s^2] and max_translation [m/s^2] times dt [s], each part along the change it
    asks for: a switch blends over a few ticks."""
    limited = twist.copy()
    for part, bound in ((0, max_rotation * dt), (3, max_translation * dt)):
        change = twist[part : part + 3] - previous[part : part + 3]
        size = math.sqrt(change[0] ** 2 + change[1] ** 2 + change[2] ** 2)
        if size > bound:
            limited[part : part + 3] = previous[part : part + 3] + change * (bound / size)
    return limited
