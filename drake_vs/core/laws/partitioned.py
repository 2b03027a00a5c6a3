"""Partitioned IBVS (Corke and Hutchinson, IEEE T-RA 2001): the rotation about and the
translation along the optical axis from two image features of their own, the other four
degrees of freedom from the points, the classic cure for IBVS's retreat under rotations
about the optical axis.

On the consistent points, in normalised coordinates (K_hat):

- omega_z = rotation_gain * (theta - theta*), theta the angle of the segment between the
  two of them farthest apart in the desired view, the difference wrapped to (-pi, pi]
  (the image turns by -omega_z): a rotation of the whole view, whatever its size, is
  turned back the short way;
- v_z = depth_gain * ln(sigma* / sigma), sigma the square root of the points' second
  central moment mu20 + mu02 (their spread), which grows as the camera nears them;
- [omega_x, omega_y, v_x, v_y] = L_xy^+ (-lambda e - L_z [omega_z, v_z]), L the
  interaction matrix at the current points and the desired depths (as IBVS), split into
  those four columns (L_xy) and the two above (L_z); lambda is controller.gains.image.
"""

from dataclasses import dataclass

import numpy as np

from drake_vs.core.camera import interaction_matrix, normalize_visible
from drake_vs.core.law import Law, View
from drake_vs.core.laws.pbvs import without_points
from drake_vs.core.switching import S1, Mode

_HOLD = int(Mode.HOLD)
XY, Z = [0, 1, 3, 4], [2, 5]  # the columns of [omega; v]: the four of L_xy, then omega_z and v_z


@dataclass
class PartitionedConfig:
    """controller.partitioned: the gains of the partitioned law's own axes."""

    rotation_gain: float = 0.1  # gamma of omega_z [1/s]
    depth_gain: float = 0.1  # gamma of v_z [m/s], per unit of ln(sigma* / sigma)


def check(config: PartitionedConfig, scenario) -> str | None:
    if not (config.rotation_gain > 0 and config.depth_gain > 0):
        return f"rotation_gain and depth_gain must be positive, got {config.rotation_gain} and {config.depth_gain}"
    return None


def segment_angle(m: np.ndarray, m_desired: np.ndarray) -> float:
    """theta* - theta [rad] in (-pi, pi]: the turn about the optical axis that brings the
    segment between the two points farthest apart in the desired view m_desired (n, 2)
    from its direction in the current view m (n, 2) to its desired one."""
    gaps = np.linalg.norm(m_desired[:, None, :] - m_desired[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmax(gaps), gaps.shape)
    now, desired = m[j] - m[i], m_desired[j] - m_desired[i]
    turn = np.arctan2(desired[1], desired[0]) - np.arctan2(now[1], now[0])
    return float(np.pi - (np.pi - turn) % (2.0 * np.pi))


def spread(m: np.ndarray) -> float:
    """sigma: the square root of mu20 + mu02, the points' (n, 2) second central moment."""
    return float(np.sqrt(np.sum((m - m.mean(axis=0)) ** 2) / len(m)))


def partitioned_twist(m, m_desired, depths_desired, gain, rotation_gain, depth_gain) -> np.ndarray:
    """The twist [omega; v] (C) [rad/s; m/s] of partitioned IBVS for the points m (n, 2)
    and their desired m_desired at the desired depths [m]."""
    twist = np.zeros(6)
    twist[2] = -rotation_gain * segment_angle(m, m_desired)  # the image turns by -omega_z
    twist[5] = depth_gain * np.log(spread(m_desired) / spread(m))
    L = interaction_matrix(m, depths_desired)
    e = (m - m_desired).ravel()
    twist[XY] = np.linalg.lstsq(L[:, XY], -gain * e - L[:, Z] @ twist[Z], rcond=None)[0]
    return twist


def step(spec, config: PartitionedConfig, view: View, memory: np.ndarray):
    c = view.consistent
    if without_points(view, 3):
        return _HOLD, np.zeros(6), memory
    m = normalize_visible(view.pixels, c, spec.K_hat_inv)
    gains = (spec.gains.image, config.rotation_gain, config.depth_gain)
    return S1, partitioned_twist(m, spec.m_desired[c], spec.depths_desired[c], *gains), memory


LAW = Law("partitioned", step, config=PartitionedConfig, check=check)
