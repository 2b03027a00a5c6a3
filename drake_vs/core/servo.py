"""The servo core: one control tick, from measured pixels to a commanded twist.

A tick has two halves, each a compiled function of the spec, its own memory and the
measurement, so that the LeafSystems, plain loops and tests all run the same tick:

- `estimate`: the relative pose (r, t/|t|, parallax, quality) and the image error from
  the visible points, the essential fit of the previous tick moved by the commanded
  twist as a warm start;
- `control`: the mode and the twist, from where the points lie, where the missing ones
  were last seen, and the estimate.

Everything a tick carries is a flat vector, the form a Diagram's ports and discrete
state hold: the measurement (3n: the pixels (u, v) [px] of every point, then 1 for
each visible point, else 0), the estimate (Estimate.SIZE), the command (Command.SIZE:
the twist [omega; v] (frame C) [rad/s; m/s], the mode and the estimate it came from)
and the controller's memory (3 + 3n). `Estimate`, `Command` and `Memory` name their
parts. `ServoCore` steps both halves for loops outside a Diagram.
"""

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.barrier import FILTERED_LAWS, ROWS_PER_POINT, Barrier, SafetyFilter, barrier_rows, shortfall
from drake_vs.core.camera import border_distance, normalize_visible, split_measurement
from drake_vs.core.estimation import (
    EssentialFit,
    EstimateStatus,
    NoiseModel,
    RelativePose,
    chi2_thresholds,
    image_error,
    relative_pose,
)
from drake_vs.core.rotation import rotation_exp
from drake_vs.core.switching import (
    LAWS,
    S1,
    S3,
    Gains,
    ImageBands,
    Mode,
    a0_edge,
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
    barrier: Barrier | None  # the safety filter of the CBF laws (core.barrier); None for the others

    def ticks(self, duration: float) -> int:
        """A duration [s] as a number of control ticks."""
        return round(duration / self.period)

    @functools.cached_property
    def _estimator_constants(self) -> tuple:
        """The spec as the compiled estimate takes it: the noise model, and the chi-squared
        thresholds for every number of visible points (rows n = 0 .. len(m_desired))."""
        noise = NoiseModel.of(self.K_hat, self.pixel_noise)
        chi2 = np.array([chi2_thresholds(n) for n in range(len(self.m_desired) + 1)])
        arrays = (self.K_hat_inv, self.m_desired)
        K_hat_inv, m_desired = (np.ascontiguousarray(a, dtype=float) for a in arrays)
        noise_terms = (noise.K2, noise.A, noise.variance, noise.angle_noise, chi2)
        return (self.period, K_hat_inv, m_desired, self.squared_error, *noise_terms)

    @functools.cached_property
    def _controller_constants(self) -> tuple:
        """The spec as the compiled control takes it. The bands and gains cross as float
        arrays, which numba takes in at half the cost of named tuples."""
        arrays = (self.K_hat, self.K_hat_inv, self.m_desired, self.depths_desired)
        bands, gains = np.array(self.bands, dtype=float), np.array(self.gains, dtype=float)
        thresholds = (self.rotation_threshold, self.stop_threshold, self.hysteresis)
        ticks = (self.ticks(self.dwell), self.ticks(self.max_retreat))
        return (
            LAWS.index(FILTERED_LAWS.get(self.law, self.law)),
            bands,
            gains,
            *(np.ascontiguousarray(a, dtype=float) for a in arrays),
            *map(float, thresholds),
            *ticks,
            float(self.terminal_error),
        )

    @functools.cached_property
    def _safety_filter(self) -> SafetyFilter:
        """The CBF laws' QP, built once per spec (one per simulated servo, which a sweep
        builds in its worker; the program is neither shared between threads nor pickled)."""
        return SafetyFilter(ROWS_PER_POINT * len(self.m_desired), self.barrier.depth_scale)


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


# The estimate vector: the offset at which each part begins, read by Estimate and by the
# compiled kernels alike (numba cannot read Estimate's fields).
_STATUS, _R, _T_DIR, _PARALLAX, _RESIDUAL, _IMAGE_ERROR = 0, 1, 4, 7, 8, 9
_HAS_FIT, _FIT_R, _FIT_T, _FIT_COST = 10, 11, 20, 23
ESTIMATE_SIZE = 24


@dataclass(frozen=True)
class Estimate:
    """What the estimator hands the controller at a tick, named.

    As a vector (SIZE): [status, r (3), t_dir (3), parallax, residual_px, image_error],
    then the warm start [has_fit, R_CW (9, row-major), t_dir (3), cost]. image_error is
    eq. (2) over the visible points [normalised units], inf if none. warm_start: where
    the next tick's fit starts (this tick's fit, or the prior if none).
    """

    pose: RelativePose
    image_error: float
    warm_start: EssentialFit | None

    SIZE = ESTIMATE_SIZE

    def as_vector(self) -> np.ndarray:
        p, fit = self.pose, self.warm_start
        r, t_dir = np.asarray(p.r, dtype=float), np.asarray(p.t_dir, dtype=float)
        x = _estimate_vector(int(p.status), r, t_dir, p.parallax, p.residual_px, self.image_error)
        if fit is not None:
            _set_warm_start(x, np.ascontiguousarray(fit.R_CW, dtype=float), np.asarray(fit.t_dir, float), fit.cost)
        return x

    @staticmethod
    def from_vector(x: np.ndarray) -> "Estimate":
        fit = None
        if x[_HAS_FIT] > 0.5:
            R_CW, t_fit = x[_FIT_R : _FIT_R + 9].reshape(3, 3).copy(), x[_FIT_T : _FIT_T + 3].copy()
            fit = EssentialFit(R_CW, t_fit, float(x[_FIT_COST]))
        r, t_dir = x[_R : _R + 3].copy(), x[_T_DIR : _T_DIR + 3].copy()
        status, parallax, residual = EstimateStatus(int(x[_STATUS])), float(x[_PARALLAX]), float(x[_RESIDUAL])
        return Estimate(RelativePose(status, r, t_dir, parallax, residual, fit), float(x[_IMAGE_ERROR]), fit)

    @staticmethod
    def unpack(rows: np.ndarray) -> dict:
        """The logged vectors (N, SIZE) as named arrays (the Trajectory's fields)."""
        return {
            "image_error": rows[:, _IMAGE_ERROR].copy(),
            "estimate_status": rows[:, _STATUS].astype(int),
            "estimate_residual": rows[:, _RESIDUAL].copy(),
            "r_estimate": rows[:, _R : _R + 3].copy(),
            "t_dir_estimate": rows[:, _T_DIR : _T_DIR + 3].copy(),
            "parallax": rows[:, _PARALLAX].copy(),
        }


@numba.njit(cache=CACHE_KERNELS)
def _estimate_vector(status, r, t_dir, parallax, residual, error) -> np.ndarray:
    """An estimate vector without a warm start."""
    x = np.zeros(ESTIMATE_SIZE)
    x[_STATUS], x[_R : _R + 3], x[_T_DIR : _T_DIR + 3] = status, r, t_dir
    x[_PARALLAX], x[_RESIDUAL], x[_IMAGE_ERROR] = parallax, residual, error
    return x


@numba.njit(cache=CACHE_KERNELS)
def _set_warm_start(x, R_CW, t_dir, cost) -> None:
    x[_HAS_FIT], x[_FIT_R : _FIT_R + 9], x[_FIT_T : _FIT_T + 3], x[_FIT_COST] = 1.0, R_CW.ravel(), t_dir, cost


# The command vector: the twist, the mode, then the estimate the twist was computed from.
_TWIST, _MODE, _USED = 0, 6, 7
COMMAND_SIZE = _USED + ESTIMATE_SIZE


class Command:
    """What the controller decides at a tick, as one vector (SIZE), the form its discrete
    state and its output hold: [twist [omega; v] (frame C) [rad/s; m/s] (6), mode (a
    Mode), the estimate vector it was computed from (Estimate.SIZE)]. The next tick's
    estimate starts from it: the twist has been held since, and the estimate's warm start
    is moved by it."""

    SIZE = COMMAND_SIZE
    TWIST, MODE, ESTIMATE = _TWIST, _MODE, _USED  # where the twist, the mode and the estimate begin

    @staticmethod
    def initial() -> np.ndarray:
        """The command before the first tick: no twist, S1, no estimate (no warm start)."""
        x = np.zeros(COMMAND_SIZE)
        x[_MODE] = S1
        return x

    @staticmethod
    def split(x: np.ndarray) -> tuple[Mode, np.ndarray]:
        """(mode, twist [omega; v]) of a command vector."""
        return Mode(int(x[_MODE])), x[_TWIST : _TWIST + 6].copy()

    @staticmethod
    def unpack(rows: np.ndarray) -> dict:
        """The logged vectors (N, SIZE) as named arrays (the Trajectory's fields)."""
        return {
            "state": rows[:, _MODE].astype(int),
            "omega": rows[:, _TWIST : _TWIST + 3].copy(),
            "v": rows[:, _TWIST + 3 : _TWIST + 6].copy(),
            **Estimate.unpack(rows[:, _USED:]),
        }


@numba.njit(cache=CACHE_KERNELS)
def _command(mode, twist, estimate) -> np.ndarray:
    """The command vector of a mode, a twist and the estimate vector they came from."""
    x = np.empty(COMMAND_SIZE)
    x[_TWIST : _TWIST + 6], x[_MODE], x[_USED:] = twist, mode, estimate
    return x


def estimate(spec: ServoSpec, measurement: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The estimate (Estimate.SIZE) from a measurement (3n) and the previous tick's
    command (Command): the twist held since, and the estimate whose warm start it moves
    (Command.initial(): none)."""
    return _estimate(measurement, command, *spec._estimator_constants)


@numba.njit(cache=CACHE_KERNELS)
def _estimate(measurement, command, period, K_hat_inv, m_desired, squared, K2, A, variance, angle_noise, chi2):
    twist, prior = command[_TWIST : _TWIST + 6], command[_USED:]
    pixels, visible = split_measurement(measurement)
    m = normalize_visible(pixels, visible, K_hat_inv)
    m_desired = m_desired[visible]
    n = m.shape[0]
    error = image_error(m, m_desired, squared) if n > 0 else np.inf
    # The prior fit moved by the held twist: frame C turns by exp(omega dt), so R_CW and
    # t_dir turn by its inverse. The translation's own effect on t_dir needs |t|, which
    # is not observed, and is left to the refinement.
    has_prior = prior[_HAS_FIT] > 0.5
    R_turn = rotation_exp(-period * twist[:3])
    R_prior = R_turn @ np.ascontiguousarray(prior[_FIT_R : _FIT_R + 9]).reshape(3, 3)
    t_prior = R_turn @ np.ascontiguousarray(prior[_FIT_T : _FIT_T + 3])
    status, r, t_dir, parallax, residual, has_fit, R, t, cost = relative_pose(
        m,
        m_desired,
        K2,
        A,
        variance,
        angle_noise,
        chi2[n],
        has_prior,
        R_prior,
        t_prior,
        prior[_FIT_COST],
    )
    x = _estimate_vector(status, r, t_dir, parallax, residual, error)
    if has_fit:
        _set_warm_start(x, R, t, cost)
    elif has_prior:
        _set_warm_start(x, R_prior, t_prior, prior[_FIT_COST])
    return x


@dataclass(frozen=True)
class Memory:
    """The controller's memory between ticks, named.

    state: the last state of Table I (S1, S2R, S2T, S3), held for how many ticks before
    the last; last_margin (n,) [px]: each point's distance to the border when last seen
    (inf: not seen yet); zones (n,): each point's zone of Table I when last seen
    (switching.point_zones); given_up (n,): missing points no longer waited for;
    retreat: ticks spent backing off for missing points. As a vector (3 + 3n):
    [state, held, retreat, last_margin (n), zones (n), given_up (n)].
    """

    state: Mode
    held: int
    last_margin: np.ndarray
    zones: np.ndarray
    given_up: np.ndarray
    retreat: int

    @staticmethod
    def initial(n: int) -> np.ndarray:
        """The memory vector before the first tick."""
        return Memory(Mode.S1, 0, np.full(n, np.inf), np.zeros(n, int), np.zeros(n, bool), 0).as_vector()

    def as_vector(self) -> np.ndarray:
        points = (np.asarray(a, dtype=float) for a in (self.last_margin, self.zones, self.given_up))
        return _memory_vector(int(self.state), int(self.held), int(self.retreat), *points)

    @staticmethod
    def from_vector(x: np.ndarray) -> "Memory":
        state, held, retreat, last_margin, zones, given_up = _memory_parts(x)
        return Memory(Mode(state), held, last_margin.copy(), zones, given_up, retreat)


@numba.njit(cache=CACHE_KERNELS)
def _memory_parts(x: np.ndarray):
    """(state, held, retreat, last_margin, zones, given_up) of a memory vector (3 + 3n):
    [state, held, retreat, then n values of each per-point part]."""
    n = (x.shape[0] - 3) // 3
    return int(x[0]), int(x[1]), int(x[2]), x[3 : 3 + n], x[3 + n : 3 + 2 * n].astype(np.int64), x[3 + 2 * n :] > 0.5


@numba.njit(cache=CACHE_KERNELS)
def _memory_vector(state, held, retreat, last_margin, zones, given_up) -> np.ndarray:
    """The memory vector of _memory_parts."""
    n = last_margin.shape[0]
    x = np.empty(3 + 3 * n)
    x[0], x[1], x[2] = state, held, retreat
    x[3 : 3 + n], x[3 + n : 3 + 2 * n], x[3 + 2 * n :] = last_margin, zones, given_up
    return x


def control(spec: ServoSpec, memory: np.ndarray, measurement: np.ndarray, estimate: np.ndarray):
    """One control decision: (command, next memory) from the memory vector, the
    measurement (3n) and the tick's estimate vector; the command (Command) holds the mode,
    the twist and that estimate.

    A missing point last seen in the bands is escaping: the switching law backs off (S3,
    which needs no pose estimate) until it returns, for at most max_retreat seconds, after
    which it is given up. A missing point last seen inside A0, or given up, is occluded:
    it is left out, and the servo goes on with the visible points (holding if fewer than
    8 remain). The baselines leave every missing point out.

    The CBF laws pass their baseline's twist through the safety filter (core.barrier):
    FILTERED when it changed the twist (CONVERGED stays), FALLBACK (backward motion, law
    (5)) when its QP has no solution.
    """
    command, memory = _control(memory, measurement, estimate, *spec._controller_constants)
    if spec.barrier is not None:
        mode, twist = _filter(spec, int(command[_MODE]), command[_TWIST : _TWIST + 6].copy(), measurement, estimate)
        command[_MODE], command[_TWIST : _TWIST + 6] = mode, twist
    return command, memory


def _filter(spec: ServoSpec, mode: int, nominal: np.ndarray, measurement: np.ndarray, estimate: np.ndarray):
    """(mode, twist [omega; v] (frame C) [rad/s; m/s]) after the safety filter, from the
    law's mode and nominal twist (HOLD's zero twist too), the measurement (3n) and the
    estimate vector (Estimate). The nominal ones if the twist meets every row; at the goal
    (CONVERGED) the mode stays, whatever the filter does. Otherwise FILTERED and the QP's
    twist, or FALLBACK and law (5), backward motion, which moves every point towards the
    principal point at any depth."""
    A, lower = barrier_rows(measurement, spec.K_hat, spec.K_hat_inv, spec.bands.width, spec.bands.height, spec.barrier)
    if shortfall(A, lower, nominal) == 0.0:
        return mode, nominal
    twist = spec._safety_filter.solve(nominal, A, lower)
    if twist is None:
        r, t_dir = estimate[_R : _R + 3], estimate[_T_DIR : _T_DIR + 3]
        return _FALLBACK, pose_twist(S3, r, t_dir, estimate[_PARALLAX], estimate[_IMAGE_ERROR], spec.gains)
    return (mode if mode == _CONVERGED else _FILTERED), twist


_SWITCHING, _PBVS, _IBVS = (LAWS.index(law) for law in ("switching", "pbvs", "ibvs"))
_CONVERGED, _HOLD, _TERMINAL = int(Mode.CONVERGED), int(Mode.HOLD), int(Mode.TERMINAL)
_FILTERED, _FALLBACK = int(Mode.FILTERED), int(Mode.FALLBACK)
_UNUSABLE = (int(EstimateStatus.TOO_FEW_POINTS), int(EstimateStatus.DEGENERATE))


@numba.njit(cache=CACHE_KERNELS)
def _control(
    memory,
    measurement,
    estimate,
    law,
    bands,
    gains,
    K_hat,
    K_hat_inv,
    m_desired,
    depths_desired,
    rotation_threshold,
    stop_threshold,
    hysteresis,
    dwell_ticks,
    retreat_ticks,
    terminal_error,
):
    bands = ImageBands(bands[0], bands[1], bands[2], bands[3])
    gains = Gains(gains[0], gains[1], gains[2], gains[3])
    pixels, visible = split_measurement(measurement)
    last_state, held, retreat, last_margin, last_zones, given_up = _memory_parts(memory)
    status, r, t_dir = int(estimate[_STATUS]), estimate[_R : _R + 3], estimate[_T_DIR : _T_DIR + 3]
    parallax, error = estimate[_PARALLAX], estimate[_IMAGE_ERROR]
    # The memory of a missing point is where it was last seen.
    margins = np.where(visible, border_distance(pixels, bands.width, bands.height), last_margin)
    zones = np.where(visible, point_zones(margins, last_zones, bands, hysteresis), last_zones)
    escaping = ~visible & (last_margin < a0_edge(bands)) & ~given_up
    given_up = given_up & ~visible
    if law == _SWITCHING and escaping.any() and retreat >= retreat_ticks:
        given_up |= escaping
        escaping[:] = False
    if law == _SWITCHING and escaping.any() and visible.any():
        state = mode = S3
        twist = pose_twist(S3, r, t_dir, parallax, error, gains)
    elif status == _UNUSABLE[0] or status == _UNUSABLE[1]:
        state, mode, twist = S1, _HOLD, np.zeros(6)
    else:
        m = normalize_visible(pixels, visible, K_hat_inv)
        m_desired, depths_desired = m_desired[visible], depths_desired[visible]
        state = mode = S1
        if law == _IBVS:
            twist = ibvs_twist(m, m_desired, depths_desired, gains.image)
        elif law == _PBVS:
            twist = pose_twist(S1, r, t_dir, parallax, error, gains)
        else:
            # Table I, keeping the last state for at least the dwell unless Table I asks
            # for a more restrictive one (S3 is never delayed).
            near = zones[visible]
            state = switching_mode(pixels[visible], m, near, r, t_dir, bands, K_hat, rotation_threshold, hysteresis)
            relaxes = restriction(state) <= restriction(last_state)
            if state != last_state and relaxes and held < dwell_ticks:
                state = last_state
            mode = state
            if state == S1 and (near == 0).all() and error < terminal_error:
                mode = _TERMINAL
                twist = ibvs_twist(m, m_desired, depths_desired, gains.image)
            else:
                twist = pose_twist(state, r, t_dir, parallax, error, gains)
    retreat = retreat + 1 if escaping.any() else 0
    held = held + 1 if state == last_state else 0
    if (mode == S1 or mode == _TERMINAL) and error < stop_threshold:
        mode = _CONVERGED
    memory = _memory_vector(state, held, retreat, margins, zones, given_up.astype(np.float64))
    return _command(mode, twist, estimate), memory


class ServoCore:
    """The servo stepped outside a Diagram: the same two halves of a tick, with their
    memories kept here (in a Diagram, they are the systems' discrete state)."""

    def __init__(self, spec: ServoSpec):
        self.spec = spec
        self.command = Command.initial()
        self.memory = Memory.initial(len(spec.m_desired))

    def step(self, pixels: np.ndarray, visible: np.ndarray) -> tuple[Mode, np.ndarray, Estimate]:
        """One tick on measured pixels (n, 2) [px] and the visibility mask (n,), the
        previous twist having been held for one period: (mode, twist [omega; v], estimate)."""
        measurement = np.concatenate((np.ravel(pixels), visible)).astype(float)
        est = estimate(self.spec, measurement, self.command)
        self.command, self.memory = control(self.spec, self.memory, measurement, est)
        return *Command.split(self.command), Estimate.from_vector(est)
