"""The servo core: one control tick, from measured pixels to a commanded twist.

A tick has two halves, each a plain function of the spec, its own memory and the
measurements, so that the LeafSystems, plain loops and tests all run the same tick:

- `estimate`: the relative pose (r, t/|t|, parallax, quality) and the image error from
  the visible points, the essential fit of the previous tick moved by the commanded
  twist (`predict`) as a warm start;
- `control`: the mode and the twist, from where the points lie, where the missing ones
  were last seen, and the estimate.

`ServoCore` steps both for loops outside a Diagram.
"""

import math
from dataclasses import dataclass

import numpy as np

from drake_vs.core.camera import normalize
from drake_vs.core.estimation import EssentialFit, EstimateStatus, RelativePose, estimate_relative_pose, image_error
from drake_vs.core.rotation import rotation_exp
from drake_vs.core.switching import (
    Gains,
    ImageBands,
    Mode,
    ibvs_twist,
    point_zones,
    pose_twist,
    restriction,
    switching_mode,
)


@dataclass(frozen=True)
class ServoSpec:
    """Everything a tick needs besides the measurements, built once from a scenario."""

    law: str  # one of switching.LAWS
    period: float  # control period [s]
    bands: ImageBands
    K_hat: np.ndarray  # (3, 3) the controller's intrinsics estimate
    K_hat_inv: np.ndarray  # (3, 3) its inverse
    m_desired: np.ndarray  # (n, 2) desired normalised points (through K_hat)
    depths_desired: np.ndarray  # (n,) desired depths [m], for IBVS only
    gains: Gains
    rotation_threshold: float  # |r| below which S1 is used with points in A1 [rad]
    stop_threshold: float  # image error below which the servo is at the goal [normalised units]
    squared_error: bool  # eq. (2) as a mean of squared norms
    pixel_noise: float  # measurement noise the estimator assumes [px]
    hysteresis: float  # band hysteresis of Table I [px]
    dwell: float  # shortest time in a state of Table I before a switch that restricts no more [s]
    max_retreat: float  # longest backward motion waiting for missing points [s]
    terminal_error: float  # image error below which IBVS finishes inside A0; 0: never

    def ticks(self, duration: float) -> int:
        """A duration [s] as a number of control ticks."""
        return round(duration / self.period)


def noise_image_error(K_hat_inv: np.ndarray, pixel_noise: float, squared: bool = False) -> float:
    """The expected image error [normalised units] of noise alone: the mean of |A n| (or
    |A n|^2) for Gaussian pixel noise n of standard deviation pixel_noise [px] per axis,
    A the pixel-to-normalised block of K_hat^-1."""
    A = K_hat_inv[:2, :2]
    l1, l2 = pixel_noise**2 * np.linalg.eigvalsh(A @ A.T)
    if squared:
        return float(l1 + l2)
    # |x| = r sqrt(l1 cos^2 phi + l2 sin^2 phi), r Rayleigh (mean sqrt(pi / 2)), phi uniform.
    phi = np.linspace(0.0, 2.0 * np.pi, 256, endpoint=False)
    return float(math.sqrt(math.pi / 2.0) * np.mean(np.sqrt(l1 * np.cos(phi) ** 2 + l2 * np.sin(phi) ** 2)))


@dataclass(frozen=True)
class Estimate:
    """What the estimator hands the controller at a tick."""

    pose: RelativePose
    image_error: float  # eq. (2) over the visible points [normalised units]; inf if none
    m: np.ndarray  # (v, 2) the visible points, normalised through K_hat
    warm_start: EssentialFit | None  # where the next tick's fit starts: this one's, or the prior if none

    VECTOR_SIZE = 10

    def as_vector(self) -> np.ndarray:
        """[status, r (3), t_dir (3), parallax, residual_px, image_error], for logs."""
        p = self.pose
        return np.concatenate(([float(p.status)], p.r, p.t_dir, [p.parallax, p.residual_px, self.image_error]))

    @staticmethod
    def unpack(rows: np.ndarray) -> dict:
        """The logged vectors (N, VECTOR_SIZE) as named arrays (the Trajectory's fields)."""
        return {
            "image_error": rows[:, 9].copy(),
            "estimate_status": rows[:, 0].astype(int),
            "estimate_residual": rows[:, 8].copy(),
            "r_estimate": rows[:, 1:4].copy(),
            "t_dir_estimate": rows[:, 4:7].copy(),
            "parallax": rows[:, 7].copy(),
        }


def estimate(spec: ServoSpec, pixels: np.ndarray, visible: np.ndarray, prior: EssentialFit | None) -> Estimate:
    """The estimate from measured pixels (n, 2) [px] and the visibility mask (n,)."""
    m = normalize(pixels[visible], spec.K_hat_inv)
    m_desired = spec.m_desired[visible]
    error = image_error(m, m_desired, spec.squared_error) if visible.any() else math.inf
    pose = estimate_relative_pose(m, m_desired, spec.K_hat, spec.pixel_noise, prior)
    return Estimate(pose, error, m, pose.essential if pose.essential is not None else prior)


def predict(fit: EssentialFit | None, twist: np.ndarray, dt: float) -> EssentialFit | None:
    """An essential fit moved by holding the body twist [omega; v] for dt [s]: frame C
    turns by exp(omega dt), so R_CW and t_dir turn by its inverse. The translation's own
    effect on t_dir needs |t|, which is not observed, and is left to the refinement."""
    if fit is None:
        return None
    R_turn = rotation_exp(-dt * np.asarray(twist[:3], dtype=float))
    return EssentialFit(R_turn @ fit.R_CW, R_turn @ fit.t_dir, fit.cost)


@dataclass(frozen=True)
class Memory:
    """The controller's memory between ticks.

    state: the last state of Table I (S1, S2R, S2T, S3), held for how many ticks before
    the last; last_margin (n,) [px]: each point's distance to the border when last seen
    (inf: not seen yet); zones (n,): each point's zone of Table I when last seen
    (switching.point_zones); given_up (n,): missing points no longer waited for;
    retreat: ticks spent backing off for missing points.
    """

    state: Mode
    held: int
    last_margin: np.ndarray
    zones: np.ndarray
    given_up: np.ndarray
    retreat: int

    @staticmethod
    def initial(n: int) -> "Memory":
        return Memory(Mode.S1, 0, np.full(n, np.inf), np.zeros(n, int), np.zeros(n, bool), 0)

    def as_vector(self) -> np.ndarray:
        head = [float(self.state), self.held, self.retreat]
        return np.concatenate((head, self.last_margin, self.zones, self.given_up))

    @staticmethod
    def from_vector(x: np.ndarray) -> "Memory":
        n = (len(x) - 3) // 3
        last_margin, zones, given_up = x[3 : 3 + n].copy(), x[3 + n : 3 + 2 * n].astype(int), x[3 + 2 * n :] > 0.5
        return Memory(Mode(int(x[0])), int(x[1]), last_margin, zones, given_up, int(x[2]))


def control(
    spec: ServoSpec, memory: Memory, pixels: np.ndarray, visible: np.ndarray, est: Estimate
) -> tuple[Mode, np.ndarray, Memory]:
    """One control decision: (mode, twist [omega; v], next memory) from the measured pixels
    (n, 2) [px], the visibility mask (n,) and the tick's estimate.

    A missing point last seen in the bands is escaping: the switching law backs off (S3,
    which needs no pose estimate) until it returns, for at most max_retreat seconds, after
    which it is given up. A missing point last seen inside A0, or given up, is occluded:
    it is left out, and the servo goes on with the visible points (holding if fewer than
    8 remain). The baselines leave every missing point out.
    """
    margins = spec.bands.distances(pixels)
    zones = point_zones(margins, memory.zones, spec.bands, spec.hysteresis)
    if not visible.all():  # the memory of a missing point is where it was last seen
        zones = np.where(visible, zones, memory.zones)
        margins = np.where(visible, margins, memory.last_margin)
    escaping = ~visible & (memory.last_margin < spec.bands.a0_edge) & ~memory.given_up
    given_up = memory.given_up & ~visible
    if spec.law == "switching" and escaping.any() and memory.retreat >= spec.ticks(spec.max_retreat):
        given_up |= escaping
        escaping[:] = False
    pose, error = est.pose, est.image_error
    if spec.law == "switching" and escaping.any() and visible.any():
        state = mode = Mode.S3
        twist = pose_twist(Mode.S3, pose, error, spec.gains)
    elif pose.status in (EstimateStatus.TOO_FEW_POINTS, EstimateStatus.DEGENERATE):
        state, mode, twist = Mode.S1, Mode.HOLD, np.zeros(6)
    else:
        state, mode, twist = _law(spec, memory, pixels[visible], zones[visible], visible, est)
    retreat = memory.retreat + 1 if escaping.any() else 0
    held = memory.held + 1 if state == memory.state else 0
    if mode in (Mode.S1, Mode.TERMINAL) and error < spec.stop_threshold:
        mode = Mode.CONVERGED
    return mode, twist, Memory(state, held, margins, zones, given_up, retreat)


def _law(spec: ServoSpec, memory: Memory, pixels: np.ndarray, zones: np.ndarray, visible: np.ndarray, est: Estimate):
    """(state of Table I, mode, twist) of the law for the visible points' pixels and zones,
    with a usable estimate. The switching law keeps its last state for at least the
    dwell, unless Table I asks for a more restrictive one (S3 is never delayed)."""
    pose, error, m = est.pose, est.image_error, est.m
    if spec.law == "ibvs":
        twist = ibvs_twist(m, spec.m_desired[visible], spec.depths_desired[visible], spec.gains.image)
        return Mode.S1, Mode.S1, twist
    if spec.law == "pbvs":
        return Mode.S1, Mode.S1, pose_twist(Mode.S1, pose, error, spec.gains)
    state = switching_mode(pixels, m, zones, pose, spec.bands, spec.K_hat, spec.rotation_threshold, spec.hysteresis)
    relaxes = restriction(state) <= restriction(memory.state)
    if state != memory.state and relaxes and memory.held < spec.ticks(spec.dwell):
        state = memory.state
    if state == Mode.S1 and (zones == 0).all() and error < spec.terminal_error:
        twist = ibvs_twist(m, spec.m_desired[visible], spec.depths_desired[visible], spec.gains.image)
        return state, Mode.TERMINAL, twist
    return state, state, pose_twist(state, pose, error, spec.gains)


class ServoCore:
    """The servo stepped outside a Diagram: the same two halves of a tick, with their
    memories kept here (in a Diagram, they are the systems' discrete state)."""

    def __init__(self, spec: ServoSpec):
        self.spec = spec
        self.prior: EssentialFit | None = None
        self.memory = Memory.initial(len(spec.m_desired))
        self.twist = np.zeros(6)

    def step(self, pixels: np.ndarray, visible: np.ndarray) -> tuple[Mode, np.ndarray, Estimate]:
        """One tick on measured pixels (n, 2) [px] and the visibility mask (n,), the
        previous twist having been held for one period."""
        prior = predict(self.prior, self.twist, self.spec.period)
        est = estimate(self.spec, pixels, visible, prior)
        mode, self.twist, self.memory = control(self.spec, self.memory, pixels, visible, est)
        self.prior = est.warm_start
        return mode, self.twist, est
