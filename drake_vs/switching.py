"""The switching law of Chesi et al. (Table I) and the PBVS and IBVS baselines.

Twists are [omega; v] in the current camera frame C [rad/s; m/s]. Image errors and
normalised points use the controller's intrinsics estimate K_hat.
"""

import enum
from dataclasses import dataclass

import numpy as np

from drake_vs.camera import (
    border_distance,
    interaction_matrix,
    point_velocity_rotation,
    point_velocity_translation,
)
from drake_vs.estimation import EstimateStatus, RelativePose

LAWS = ("switching", "pbvs", "ibvs")


class Mode(enum.IntEnum):
    """The controller's mode: Table I's states, plus converged and hold."""

    CONVERGED = 0  # image error below the stop threshold: zero twist
    S1 = 1  # PBVS, law (1); the baselines report S1 while servoing
    S2R = 2  # rotation only, law (3)
    S2T = 3  # translation only, law (4)
    S3 = 4  # backward along the optical axis, law (5)
    HOLD = 5  # no usable pose estimate: zero twist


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

    def distances(self, pixels: np.ndarray) -> np.ndarray:
        """Each point's distance [px] to the image border (negative outside)."""
        return border_distance(pixels, self.width, self.height)


def moves_inward(pixels: np.ndarray, pixel_velocity: np.ndarray, bands: ImageBands) -> bool:
    """True when every point outside A0 moves, for each image side it is near (closer
    than inner + outer), away from that side."""
    margin = bands.inner + bands.outer
    u, v = pixels[:, 0], pixels[:, 1]
    du, dv = pixel_velocity[:, 0], pixel_velocity[:, 1]
    wrong = (
        ((u < margin) & (du <= 0.0))
        | ((u > bands.width - margin) & (du >= 0.0))
        | ((v < margin) & (dv <= 0.0))
        | ((v > bands.height - margin) & (dv >= 0.0))
    )
    return not wrong.any()


def switching_mode(
    pixels: np.ndarray,
    m: np.ndarray,
    pose: RelativePose,
    bands: ImageBands,
    K_hat: np.ndarray,
    rotation_threshold: float,
) -> Mode:
    """Table I: the state S1, S2R, S2T or S3 for the measured pixels (n, 2), their
    normalised coordinates m (n, 2) and the pose estimate. Points missing from the
    measurement count as outside A0 and A1."""
    d = bands.distances(pixels)
    in_a0 = d >= bands.inner + bands.outer
    if in_a0.all():
        return Mode.S1
    if (d < bands.outer).any():
        return Mode.S3
    if pose.r @ pose.r <= rotation_threshold**2:
        return Mode.S1
    J = K_hat[:2, :2]  # pixel velocity = J @ normalised velocity
    near = ~in_a0
    if moves_inward(pixels[near], point_velocity_rotation(m[near], pose.r) @ J.T, bands):
        return Mode.S2R
    if moves_inward(pixels[near], point_velocity_translation(m[near], pose.t_dir) @ J.T, bands):
        return Mode.S2T
    return Mode.S3


def pose_twist(mode: Mode, pose: RelativePose, error: float, gains: Gains) -> np.ndarray:
    """The twist [omega; v] of laws (1), (3), (4), (5) for a mode of Table I."""
    omega = gains.rotation * pose.r
    v = gains.translation * error * pose.t_dir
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


@dataclass(frozen=True)
class ControlLaw:
    """Everything the controller needs besides the measurements."""

    law: str  # one of LAWS
    bands: ImageBands
    K_hat: np.ndarray  # (3, 3) the controller's intrinsics estimate
    gains: Gains
    rotation_threshold: float  # rad
    stop_error: float  # image error at which the servo has converged
    m_desired: np.ndarray  # (n, 2) desired normalised points (through K_hat)
    depths_desired: np.ndarray  # (n,) [m] desired depths, for IBVS only


def control(
    law: ControlLaw,
    pixels: np.ndarray,
    m: np.ndarray,
    visible: np.ndarray,
    pose: RelativePose,
    error: float,
):
    """One control tick: (mode, twist [omega; v]) from the measured pixels (n, 2), their
    normalised coordinates m (n, 2), the visibility mask (n,), the pose estimate and the
    image error. Missing points (visible False) are ignored by the estimate and IBVS and
    count as outside the image for the switching law."""
    if pose.status == EstimateStatus.TOO_FEW_POINTS:
        return Mode.HOLD, np.zeros(6)
    if error < law.stop_error:
        return Mode.CONVERGED, np.zeros(6)
    if law.law == "ibvs":
        twist = ibvs_twist(m[visible], law.m_desired[visible], law.depths_desired[visible], law.gains.image)
        return Mode.S1, twist
    if pose.status == EstimateStatus.DEGENERATE:
        return Mode.HOLD, np.zeros(6)
    if law.law == "pbvs":
        mode = Mode.S1
    else:
        pixels = np.where(visible[:, None], pixels, -1.0)  # missing: outside the image
        mode = switching_mode(pixels, m, pose, law.bands, law.K_hat, law.rotation_threshold)
    return mode, pose_twist(mode, pose, error, law.gains)
