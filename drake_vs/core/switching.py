"""The switching law of Chesi et al. (Table I) and the PBVS and IBVS baselines.

Twists are [omega; v] in the current camera frame C [rad/s; m/s]. Image errors and
normalised points use the controller's intrinsics estimate K_hat.
"""

import enum
from dataclasses import dataclass

import numpy as np

from drake_vs.core.camera import (
    border_distance,
    interaction_matrix,
    point_velocity_rotation,
    point_velocity_translation,
)
from drake_vs.core.estimation import RelativePose

LAWS = ("switching", "pbvs", "ibvs")


class Mode(enum.IntEnum):
    """The controller's mode: Table I's states, plus converged, hold and the terminal phase."""

    CONVERGED = 0  # image error below the stop threshold, at the goal: the law keeps regulating
    S1 = 1  # PBVS, law (1); the baselines report S1 while servoing
    S2R = 2  # rotation only, law (3)
    S2T = 3  # translation only, law (4)
    S3 = 4  # backward along the optical axis, law (5)
    HOLD = 5  # no usable pose estimate and no point to bring back: zero twist
    TERMINAL = 6  # image-based terminal phase (IBVS), every point inside A0 (optional)


# How much each state of Table I restricts the motion; a dwell delays only switches that
# do not restrict it more.
_RESTRICTION = {Mode.S2R: 1, Mode.S2T: 1, Mode.S3: 2}


def restriction(mode: Mode) -> int:
    """0 for S1 (and the modes beside Table I), 1 for S2R and S2T, 2 for S3."""
    return _RESTRICTION.get(mode, 0)


@dataclass(frozen=True)
class Gains:
    """Positive gains: rotation lambda_r [1/s], translation lambda_t and backward
    lambda_b [m/s per unit image error], image (IBVS) lambda [1/s]."""

    rotation: float
    translation: float
    backward: float
    image: float


@dataclass(frozen=True)
class ImageBands:
    """The image partition of Fig. 1: A2 is the outer band along the border, A1 the
    inner band inside it, A0 the rest. Sizes in pixels."""

    width: float
    height: float
    inner: float
    outer: float

    @property
    def a0_edge(self) -> float:
        """Distance [px] from the border at which A0 begins."""
        return self.inner + self.outer

    def distances(self, pixels: np.ndarray) -> np.ndarray:
        """Each point's distance [px] to the image border (negative outside)."""
        return border_distance(pixels, self.width, self.height)


def moves_inward(pixels: np.ndarray, pixel_velocity: np.ndarray, bands: ImageBands, margin: float) -> bool:
    """True when every point moves, for each image side it is closer than `margin` [px]
    to, away from that side."""
    u, v = pixels[:, 0], pixels[:, 1]
    du, dv = pixel_velocity[:, 0], pixel_velocity[:, 1]
    wrong = (
        ((u < margin) & (du <= 0.0))
        | ((u > bands.width - margin) & (du >= 0.0))
        | ((v < margin) & (dv <= 0.0))
        | ((v > bands.height - margin) & (dv >= 0.0))
    )
    return not wrong.any()


def point_zones(margins: np.ndarray, previous: np.ndarray, bands: ImageBands, hysteresis: float) -> np.ndarray:
    """Where each point lies, with hysteresis: 0 in A0, 1 in A1, 2 in A2 (or beyond).

    margins (n,) [px]: distances to the border; previous (n,): the zones of the last
    tick. A point enters a band at the paper's edge, and leaves it for the zone inside
    only once `hysteresis` [px] past that edge, so that a point moving back and forth
    across an edge does not switch the state at every tick. Entering is never delayed:
    a point in A2 is always in zone 2.
    """
    in_a2 = (margins < bands.outer) | ((previous == 2) & (margins < bands.outer + hysteresis))
    outside_a0 = (margins < bands.a0_edge) | ((previous >= 1) & (margins < bands.a0_edge + hysteresis))
    return outside_a0.astype(int) + in_a2  # a point in zone 2 is outside A0 too


def switching_mode(
    pixels: np.ndarray,
    m: np.ndarray,
    zones: np.ndarray,
    pose: RelativePose,
    bands: ImageBands,
    K_hat: np.ndarray,
    rotation_threshold: float,
    hysteresis: float = 0.0,
) -> Mode:
    """Table I: the state S1, S2R, S2T or S3 for the measured pixels (n, 2) of the points
    that count, their normalised coordinates m (n, 2), their zones (point_zones) and the
    pose estimate. CR and CT ask the points outside A0 to move away from every side they
    are within the A0 edge (plus the hysteresis) of."""
    if (zones == 0).all():
        return Mode.S1
    if (zones == 2).any():
        return Mode.S3
    if pose.r @ pose.r <= rotation_threshold**2:
        return Mode.S1
    J = K_hat[:2, :2]  # pixel velocity = J @ normalised velocity
    near = zones > 0
    margin = bands.a0_edge + hysteresis
    if moves_inward(pixels[near], point_velocity_rotation(m[near], pose.r) @ J.T, bands, margin):
        return Mode.S2R
    if moves_inward(pixels[near], point_velocity_translation(m[near], pose.t_dir) @ J.T, bands, margin):
        return Mode.S2T
    return Mode.S3


def pose_twist(mode: Mode, pose: RelativePose, error: float, gains: Gains) -> np.ndarray:
    """The twist [omega; v] of laws (1), (3), (4), (5) for a mode of Table I.

    The translational speed is the paper's lambda_t epsilon, but never more than
    lambda_t times the parallax, the part of the image error due to translation: it
    vanishes as t -> 0 even while rotation remains, so the camera centre stops at the goal
    instead of overshooting it while the rotation finishes.
    """
    omega = gains.rotation * pose.r
    v = gains.translation * min(error, pose.parallax) * pose.t_dir
    zero = np.zeros(3)
    if mode == Mode.S1:
        return np.concatenate((omega, v))
    if mode == Mode.S2R:
        return np.concatenate((omega, zero))
    if mode == Mode.S2T:
        return np.concatenate((zero, v))
    if mode == Mode.S3:
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, -gains.backward * error])
    return np.zeros(6)


def ibvs_twist(m: np.ndarray, m_desired: np.ndarray, depths_desired: np.ndarray, gain: float):
    """Classic IBVS: [omega; v] = -gain L^+ (m - m*), with the interaction matrix at the
    current points and the desired depths [m] (the depths are not measured)."""
    L = interaction_matrix(m, depths_desired)
    return -gain * np.linalg.lstsq(L, (m - m_desired).ravel(), rcond=None)[0]
