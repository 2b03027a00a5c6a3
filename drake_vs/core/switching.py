"""The maths of the switching law of Chesi et al. (Table I) and of the PBVS and IBVS
baselines; the laws themselves are core.laws.

Twists are [omega; v] in the current camera frame C [rad/s; m/s]. Image errors and
normalised points use the controller's intrinsics estimate K_hat.
"""

import enum
from typing import NamedTuple

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.camera import (
    border_distance,
    interaction_matrix,
    point_velocity_rotation,
    point_velocity_translation,
)


class Mode(enum.IntEnum):
    """The controller's mode: Table I's states, plus converged, hold, the terminal phase and
    the CBF filter's two outcomes."""

    CONVERGED = 0  # image error below the stop threshold, at the goal: the law keeps regulating
    S1 = 1  # PBVS, law (1); the baselines report S1 while servoing
    S2R = 2  # rotation only, law (3)
    S2T = 3  # translation only, law (4)
    S3 = 4  # backward along the optical axis, law (5)
    HOLD = 5  # no usable pose estimate and no point to bring back: zero twist
    TERMINAL = 6  # image-based terminal phase (IBVS), every point inside A0 (optional)
    FILTERED = 7  # CBF laws: the safety filter changed the nominal twist
    FALLBACK = 8  # CBF laws: the filter's QP had no solution; backward motion, law (5)


# The modes as the compiled functions see them (plain ints).
S1, S2R, S2T, S3 = int(Mode.S1), int(Mode.S2R), int(Mode.S2T), int(Mode.S3)


@numba.njit(cache=CACHE_KERNELS)
def restriction(mode: int) -> int:
    """How much a state of Table I restricts the motion: 0 for S1 (and the modes beside
    Table I), 1 for S2R and S2T, 2 for S3. A dwell delays only switches that do not
    restrict it more."""
    return 2 if mode == S3 else (1 if mode == S2R or mode == S2T else 0)


class Gains(NamedTuple):
    """Positive gains: rotation lambda_r [1/s], translation lambda_t and backward
    lambda_b [m/s per unit image error], image (IBVS) lambda [1/s]."""

    rotation: float
    translation: float
    backward: float
    image: float


class ImageBands(NamedTuple):
    """The image partition of Fig. 1: A2 is the outer band along the border, A1 the
    inner band inside it, A0 the rest. Sizes in pixels."""

    width: float
    height: float
    inner: float
    outer: float

    @property
    def a0_edge(self) -> float:
        """Distance [px] from the border at which A0 begins (inner + outer)."""
        return a0_edge(self)

    def distances(self, pixels: np.ndarray) -> np.ndarray:
        """Each point's distance [px] to the image border (negative outside)."""
        return border_distance(pixels, self.width, self.height)


@numba.njit(cache=CACHE_KERNELS)
def a0_edge(bands: ImageBands) -> float:
    """Distance [px] from the border at which A0 begins: the inner and outer bands."""
    return bands.inner + bands.outer


@numba.njit(cache=CACHE_KERNELS)
def moves_inward(pixels: np.ndarray, pixel_velocity: np.ndarray, bands: ImageBands, margin: float) -> bool:
    """True when every point moves, for each image side it is closer than `margin` [px]
    to, away from that side."""
    for i in range(pixels.shape[0]):
        u, v = pixels[i, 0], pixels[i, 1]
        du, dv = pixel_velocity[i, 0], pixel_velocity[i, 1]
        if (u < margin and du <= 0.0) or (u > bands.width - margin and du >= 0.0):
            return False
        if (v < margin and dv <= 0.0) or (v > bands.height - margin and dv >= 0.0):
            return False
    return True


@numba.njit(cache=CACHE_KERNELS)
def point_zones(margins: np.ndarray, previous: np.ndarray, bands: ImageBands, hysteresis: float) -> np.ndarray:
    """Where each point lies, with hysteresis: 0 in A0, 1 in A1, 2 in A2 (or beyond).

    margins (n,) [px]: distances to the border; previous (n,): the zones of the last
    tick. A point enters a band at the paper's edge, and leaves it for the zone inside
    only once `hysteresis` [px] past that edge, so that a point moving back and forth
    across an edge does not switch the state at every tick. Entering is never delayed:
    a point in A2 is always in zone 2.
    """
    edge = a0_edge(bands)
    zones = np.empty(margins.shape[0], np.int64)
    for i in range(margins.shape[0]):
        in_a2 = margins[i] < bands.outer or (previous[i] == 2 and margins[i] < bands.outer + hysteresis)
        outside_a0 = margins[i] < edge or (previous[i] >= 1 and margins[i] < edge + hysteresis)
        zones[i] = int(outside_a0) + int(in_a2)  # a point in zone 2 is outside A0 too
    return zones


@numba.njit(cache=CACHE_KERNELS)
def switching_mode(pixels, m, zones, r, t_dir, bands: ImageBands, K_hat, rotation_threshold, hysteresis=0.0) -> int:
    """Table I: the state S1, S2R, S2T or S3 for the measured pixels (n, 2) of the points
    that count, their normalised coordinates m (n, 2), their zones (point_zones) and the
    pose estimate's r and t_dir. CR and CT ask the points outside A0 to move away from
    every side they are within the A0 edge (plus the hysteresis) of."""
    if (zones == 0).all():
        return S1
    if (zones == 2).any():
        return S3
    if r @ r <= rotation_threshold**2:
        return S1
    J_T = np.ascontiguousarray(K_hat[:2, :2].T)  # pixel velocity = normalised velocity @ J_T
    near = zones > 0
    pixels_near, m_near = pixels[near], m[near]
    margin = a0_edge(bands) + hysteresis
    if moves_inward(pixels_near, point_velocity_rotation(m_near, r) @ J_T, bands, margin):
        return S2R
    if moves_inward(pixels_near, point_velocity_translation(m_near, t_dir) @ J_T, bands, margin):
        return S2T
    return S3


@numba.njit(cache=CACHE_KERNELS)
def blend_fraction(pixels, own, other, bands: ImageBands, share: float, rate: float) -> float:
    """The largest fraction in [0, 1] of a second motion that may join a state's own, for
    points at pixels (n, 2) [px], their motion in a tick under the state's own twist
    `own` (n, 2) [px] and under the second one `other`: toward each image side, the second
    motion may move a point at most `share` of the inward motion its own gives it there,
    plus `rate` of the room it has beyond A0's edge on that side (a point in A1 has none).
    The bound grows with the room, so that the fraction changes smoothly as a point
    nears A0's edge: a point on it cannot be pushed out by the second motion alone, and
    one deep in A0 bounds nothing."""
    fraction = 1.0
    edge = a0_edge(bands)
    for i in range(pixels.shape[0]):
        u, v = pixels[i, 0], pixels[i, 1]
        # each side: the point's distance to it, and its inward direction's (u, v) components
        for distance, nu, nv in (
            (u, 1.0, 0.0),
            (bands.width - u, -1.0, 0.0),
            (v, 0.0, 1.0),
            (bands.height - v, 0.0, -1.0),
        ):
            taken = -(other[i, 0] * nu + other[i, 1] * nv)
            if taken <= 0.0:
                continue
            inward = own[i, 0] * nu + own[i, 1] * nv
            allowed = share * max(inward, 0.0) + rate * max(distance - edge, 0.0)
            fraction = min(fraction, allowed / taken)
    return fraction


@numba.njit(cache=CACHE_KERNELS)
def pose_twist(mode: int, r: np.ndarray, t_dir: np.ndarray, parallax: float, error: float, gains: Gains):
    """The twist [omega; v] of laws (1), (3), (4), (5) for a mode of Table I, from the
    estimate's r, t_dir and parallax and the image error.

    The translational speed is the paper's lambda_t epsilon, but never more than
    lambda_t times the parallax, the part of the image error due to translation: it
    vanishes as t -> 0 even while rotation remains, so the camera centre stops at the goal
    instead of overshooting it while the rotation finishes.
    """
    twist = np.zeros(6)
    if mode == S1 or mode == S2R:
        twist[:3] = gains.rotation * r
    if mode == S1 or mode == S2T:
        twist[3:] = gains.translation * min(error, parallax) * t_dir
    if mode == S3:
        twist[5] = -gains.backward * error
    return twist


@numba.njit(cache=CACHE_KERNELS)
def ibvs_twist(m: np.ndarray, m_desired: np.ndarray, depths_desired: np.ndarray, gain: float):
    """Classic IBVS: [omega; v] = -gain L^+ (m - m*), with the interaction matrix at the
    current points and the desired depths [m] (the depths are not measured)."""
    L = interaction_matrix(m, depths_desired)
    rcond = np.finfo(np.float64).eps * max(L.shape)  # numpy's default
    return -gain * np.linalg.lstsq(L, (m - m_desired).ravel(), rcond=rcond)[0]
