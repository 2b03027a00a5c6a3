"""Exact rigid motion under a constant body twist."""

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def integrate_body_twist(X_WC: RigidTransform, twist_C: np.ndarray, dt: float) -> RigidTransform:
    """The pose X_WC after holding the body twist [omega; v] (frame C) [rad/s; m/s]
    for dt [s]: X_WC exp(dt [twist]), the exponential of SE(3) in closed form."""
    phi = dt * twist_C[:3]
    rho = dt * twist_C[3:]
    angle = float(np.linalg.norm(phi))
    S = _skew(phi)
    if angle < 1e-6:  # series of the closed form below, which cancels badly here
        V = np.eye(3) + S / 2.0 + (S @ S) / 6.0
    else:
        V = np.eye(3) + (1.0 - np.cos(angle)) / angle**2 * S + (angle - np.sin(angle)) / angle**3 * (S @ S)
    R = RotationMatrix(AngleAxis(angle, phi / angle)) if angle > 0.0 else RotationMatrix()
    return X_WC @ RigidTransform(R, V @ rho)
