"""Exact rigid motion under a constant body twist."""

import math

import numpy as np
from pydrake.math import RigidTransform

from drake_vs.core.rotation import rotation_from_exponential


def integrate_body_twist(X_WC: RigidTransform, twist_C: np.ndarray, dt: float) -> RigidTransform:
    """The pose X_WC after holding the body twist [omega; v] (frame C) [rad/s; m/s]
    for dt [s]: X_WC exp(dt [twist]), the exponential of SE(3) in closed form.

    With phi = dt omega, a = |phi| and rho = dt v, the rotation is exp([phi]x) and the
    translation V rho = rho + (1 - cos a)/a^2 phi x rho + (a - sin a)/a^3 phi x (phi x rho).
    """
    px, py, pz, rx, ry, rz = (dt * np.asarray(twist_C, dtype=float)).tolist()
    angle = math.sqrt(px * px + py * py + pz * pz)
    if angle < 1e-6:  # the series of both coefficients; the closed forms cancel badly here
        c1, c2 = 0.5 - angle * angle / 24.0, 1.0 / 6.0 - angle * angle / 120.0
    else:
        c1 = (1.0 - math.cos(angle)) / angle**2
        c2 = (angle - math.sin(angle)) / angle**3
    # phi x rho, then phi x (phi x rho)
    ax, ay, az = py * rz - pz * ry, pz * rx - px * rz, px * ry - py * rx
    bx, by, bz = py * az - pz * ay, pz * ax - px * az, px * ay - py * ax
    p = np.array((rx + c1 * ax + c2 * bx, ry + c1 * ay + c2 * by, rz + c1 * az + c2 * bz))
    return X_WC @ RigidTransform(rotation_from_exponential((px, py, pz)), p)
