"""2 1/2 D visual servoing (Malis, Chaumette and Boudet, IEEE T-RA 1999): the rotation
from the estimated pose, the translation from one reference point's extended image
coordinates (x, y, log Z/Z*).

The rotation is regulated as PBVS does, omega = lambda_r r (r = theta u of R_CW,
lambda_r controller.gains.rotation). The
reference point's extended coordinates p_e = (x, y, log Z) move as
dp_e/dt = L_v v + L_omega omega, with L_v = (1/Z) A, A = [[-1, 0, x], [0, -1, y],
[0, 0, -1]] and L_omega = [[x y, -(1 + x^2), y], [1 + y^2, -x y, -x], [-y, x, 0]];
asking e = p_e - p_e* to decay at lambda (controller.gains.image) gives v = Z A^-1 (-lambda e - L_omega omega).

The depth ratio Z/Z* comes from the essential decomposition: the rays of the current
view, the estimated rotation and the desired view fix each point's depth up to the
scale that the desired depths give (prediction.depths_from_pose); the ratio is free of
that scale. Z is that depth, brought forward to now.

The reference point (controller.two_half_d.reference_point): by default (-1) the
centroid of the consistent points in 3-D, a virtual point that every seen point
supports, which lies near the image centre when the target does and is never missing
while any point is seen; or one target point by its index, the classic choice, which
the law cannot servo on (HOLD) while that point is not seen consistently. Neither keeps
the other points in the image: 2 1/2 D keeps its reference point, not the rest.
"""

from dataclasses import dataclass

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.camera import normalize
from drake_vs.core.law import Law, View
from drake_vs.core.laws.pbvs import held
from drake_vs.core.switching import S1, Mode

_HOLD = int(Mode.HOLD)


@dataclass
class TwoHalfDConfig:
    """controller.two_half_d: the point whose image and depth ratio the translation servos."""

    # The reference point: -1, the centroid of the consistent points (a virtual point);
    # i >= 0, target point i.
    reference_point: int = -1


def check(config: TwoHalfDConfig, scenario) -> str | None:
    n = len(scenario.target.points)
    if not -1 <= config.reference_point < n:
        index = config.reference_point
        return f"reference_point must be -1 (the centroid) or a target point's index below {n}, got {index}"
    return None


@numba.njit(cache=CACHE_KERNELS)
def reference(m, depths, m_desired, depths_desired, use):
    """(p (2,), Z [m], p* (2,), Z* [m]) of the reference point: the normalised point and
    depth, now and desired, of the centroid in 3-D of the points `use` (n,) marks."""
    P, P_desired = np.zeros(3), np.zeros(3)
    count = 0
    for i in range(m.shape[0]):
        if use[i]:
            P += depths[i] * np.array((m[i, 0], m[i, 1], 1.0))
            P_desired += depths_desired[i] * np.array((m_desired[i, 0], m_desired[i, 1], 1.0))
            count += 1
    P, P_desired = P / count, P_desired / count
    return P[:2] / P[2], P[2], P_desired[:2] / P_desired[2], P_desired[2]


@numba.njit(cache=CACHE_KERNELS)
def two_half_d_twist(p, Z, p_desired, Z_desired, r, rotation_gain, gain):
    """The twist [omega; v] (C) [rad/s; m/s] of 2 1/2 D servoing for the reference point
    at normalised p (2,) and depth Z [m] (desired: p_desired, Z_desired) and the rotation
    r [rad] (theta u of R_CW): omega = rotation_gain r, v = Z A^-1 (-gain e - L_omega omega)."""
    x, y = p[0], p[1]
    omega = rotation_gain * r
    e = np.array((x - p_desired[0], y - p_desired[1], np.log(Z / Z_desired)))
    L_omega = np.array(((x * y, -(1.0 + x * x), y), (1.0 + y * y, -x * y, -x), (-y, x, 0.0)))
    A_inv = np.array(((-1.0, 0.0, -x), (0.0, -1.0, -y), (0.0, 0.0, -1.0)))
    twist = np.empty(6)
    twist[:3] = omega
    twist[3:] = Z * (A_inv @ (-gain * e - L_omega @ omega))
    return twist


def step(spec, config: TwoHalfDConfig, view: View, memory: np.ndarray):
    use = view.consistent & (view.depths > 0.0)
    if config.reference_point >= 0:
        use = np.arange(spec.n) == config.reference_point
        use &= view.consistent & (view.depths > 0.0)
    if held(view) or not use.any():
        return _HOLD, np.zeros(6), memory
    m = normalize(view.pixels, spec.K_hat_inv)
    p, Z, p_desired, Z_desired = reference(m, view.depths, spec.m_desired, spec.depths_desired, use)
    if not Z > 0.0:
        return _HOLD, np.zeros(6), memory
    g = spec.gains
    return S1, two_half_d_twist(p, Z, p_desired, Z_desired, view.r, g.rotation, g.image), memory


LAW = Law("two_half_d", step, config=TwoHalfDConfig, check=check)
