"""Exact rigid motion under a constant body twist."""

import math

import numba
import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.rotation import rotation_exp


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
