"""The servo core: one control tick, from a camera's frame to a commanded twist.

A tick has two halves, each a function of the spec, its own memory and the frame, so
that the LeafSystems, plain loops and tests all run the same tick:

- `estimate`: from the frame that arrived (or none): the relative pose (r, t/|t|,
  parallax, quality), the image error, and each point where it was at the frame's
  exposure, told consistent or not. Each point is gated against where the last frame
  and the camera's motion since put it, and against the fit; the essential fit of the
  last frame, moved by that motion, is the warm start. Without a new frame, the last
  estimate is carried.
- `control`: the estimate brought forward to now over the latency (the camera's motion
  since the exposure: the rotation exactly, the translation at the depths the desired
  view gives) as a laws.View, on which the law (core.laws) steps: its mode, its twist
  and its memory. Around every law alike: a frame older than the latency plus the frame
  timeout is no frame (the view is not fresh: the laws HOLD), a carrier that no longer
  follows is HOLD, the stop threshold is CONVERGED, the CBF filter wraps the twist of
  the cbf_ laws, and the acceleration bound limits the change of the twist.

The camera's motion is the twists held since, each tick's as the carrier achieved it
(`with_achieved`; the commanded one for a carrier that does as told). Everything a tick
carries is a flat vector, the form a Diagram's ports and discrete state hold, each
described once by a layout.Layout: the measurement (3n + camera.STAMP), the estimate
(ESTIMATE, named by `Estimate`), the command (COMMAND and the twists held before it,
named by `Command`: the twist [omega; v] (frame C) [rad/s; m/s], the mode, the estimate
it came from, its time) and the law's memory (its own size). `ServoCore` steps both
halves for loops outside a Diagram.
"""

import functools
import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.barrier import ROWS_PER_POINT, Barrier, SafetyFilter, barrier_rows, shortfall
from drake_vs.core.camera import STAMP, border_distance, frame_stamp, normalize_visible, split_measurement
from drake_vs.core.estimation import (
    MIN_POINTS,
    MIN_TRACKED_POINTS,
    EssentialFit,
    EstimateStatus,
    NoiseModel,
    RelativePose,
    chi2_thresholds,
    image_error,
    model_residuals,
    relative_pose,
    without_one_outlier,
)
from drake_vs.core.law import Law, View, find_law
from drake_vs.core.layout import Layout, span
from drake_vs.core.prediction import ahead, camera_motion, depths_from_pose, forward_pose, move_points, reproject, unit
from drake_vs.core.rotation import product_3x3, rotation_exp, rotation_log
from drake_vs.core.speed import LAW, guard_bound, shaped, speed_factor
from drake_vs.core.switching import (
    S1,
    S3,
    Gains,
    ImageBands,
    Mode,
    pose_twist,
)

# A point's prediction error, on top of the noise, that the gate forgives [px]: the
# translation moved at an estimated depth, and K_hat's error, over a tick or a few
# (measured on exact runs: tests/test_servo.py).
GATE_PX = 8.0
GATE_SIGMAS = 5.0  # noise standard deviations (of the difference of two views) the gate adds
# A point without a prediction (the first frame, a point back in view), or one that
# failed the gate, is consistent when the fit explains it to this many pixels
# (Sampson's or the rotation's reprojection error), on top of GATE_SIGMAS of noise.
FIT_GATE_PX = 4.0


@dataclass(frozen=True)
class ServoSpec:
    """Everything a tick needs besides the measurements, built once from a scenario."""

    law: str  # a name laws.find_law knows
    period: float  # control period [s]
    bands: ImageBands
    K_hat: np.ndarray  # (3, 3) the controller's intrinsics estimate
    K_hat_inv: np.ndarray  # (3, 3) its inverse
    m_desired: np.ndarray  # (n, 2) desired normalised points (through K_hat)
    depths_desired: np.ndarray  # (n,) desired depths [m], for IBVS and the depths of a moved point
    gains: Gains
    stop_threshold: float  # image error below which the servo is at the goal [normalised units]
    squared_error: bool  # eq. (2) as a mean of squared norms
    pixel_noise: float  # measurement noise the estimator assumes [px]
    params: Any  # what the law's step receives (Law.params_of)
    barrier: Barrier | None  # the safety filter of the CBF laws (core.barrier); None for the others
    latency: int = 0  # control periods from a frame's exposure to its arrival, that the controller assumes
    frame_timeout: int = 10  # control periods the controller goes on from its prediction without a frame
    max_acceleration: tuple[float, float] | None = None  # [rad/s^2, m/s^2] of the commanded twist; None: no bound
    max_twist: tuple[float, float] | None = None  # [rad/s, m/s]: the budget of |omega| and |v|; None: no bound
    fastest: bool = False  # speed fastest: the law's twist scaled up to the guard and the budget (core.speed)
    guard: bool = True  # assumption 1 enforced on every twist (core.speed)

    def ticks(self, duration: float) -> int:
        """A duration [s] as a number of control ticks."""
        return round(duration / self.period)

    @property
    def history(self) -> int:
        """The twists a command holds (its own and those before it): enough to bring
        forward a frame as old as the latency and the frame timeout allow."""
        return max(self.latency + self.frame_timeout, 1)

    @property
    def n(self) -> int:
        return len(self.m_desired)

    @functools.cached_property
    def gates(self) -> tuple[float, float]:
        """(prediction gate, fit gate) [px]: a point farther than the first from where it
        was predicted, or than the second from what the fit explains, is inconsistent."""
        noise = GATE_SIGMAS * math.sqrt(2.0) * self.pixel_noise
        return GATE_PX + noise, FIT_GATE_PX + noise

    @functools.cached_property
    def _estimator_constants(self) -> tuple:
        """The spec as the compiled estimate takes it: the noise model, the chi-squared
        thresholds for every number of points (rows n = 0 .. len(m_desired)), the
        desired depths, the gates and the history's length."""
        noise = NoiseModel.of(self.K_hat, self.pixel_noise)
        chi2 = np.array([chi2_thresholds(n) for n in range(len(self.m_desired) + 1)])
        arrays = (self.K_hat, self.K_hat_inv, self.m_desired, self.depths_desired)
        K_hat, K_hat_inv, m_desired, depths_desired = (np.ascontiguousarray(a, dtype=float) for a in arrays)
        noise_terms = (noise.K2, noise.A, noise.variance, noise.angle_noise, chi2)
        return (
            self.period,
            K_hat,
            K_hat_inv,
            m_desired,
            depths_desired,
            self.squared_error,
            *noise_terms,
            *self.gates,
            self.latency,
        )

    @functools.cached_property
    def _view_constants(self) -> tuple:
        """The spec as the compiled bringing forward takes it."""
        arrays = (self.K_hat, self.K_hat_inv, self.m_desired)
        K_hat, K_hat_inv, m_desired = (np.ascontiguousarray(a, dtype=float) for a in arrays)
        return (self.period, K_hat, K_hat_inv, m_desired, self.squared_error, self.latency + self.frame_timeout)

    @functools.cached_property
    def servo_law(self) -> Law:
        """The law that spec.law names (core.laws registers them)."""
        law = find_law(self.law)
        if law is None:
            raise ValueError(f"no law named {self.law!r}")
        return law

    @functools.cached_property
    def _bands(self) -> np.ndarray:
        """The bands as the compiled laws take them: a float array, which numba takes in at
        half the cost of a named tuple (the gains likewise)."""
        return np.array(self.bands, dtype=float)

    @functools.cached_property
    def _gains(self) -> np.ndarray:
        return np.array(self.gains, dtype=float)

    @functools.cached_property
    def _max_acceleration(self) -> np.ndarray:
        """[rad/s^2, m/s^2], infinite without a bound."""
        return np.array(self.max_acceleration or (np.inf, np.inf), dtype=float)

    @functools.cached_property
    def tick_bound(self) -> tuple[str, float]:
        """What a point's image motion over the latency and one tick must not exceed
        (assumption 1), and its name: the outer band, or a law's own (a CBF law's margin) [px]."""
        if self.barrier is not None:
            return "controller.cbf.margin", self.barrier.margin
        law = self.servo_law
        if law.tick_bound is not None:
            return law.tick_bound(self, self.params)
        return "the outer band", self.bands.outer

    @functools.cached_property
    def pace(self) -> float:
        """The guard's largest motion of a point in a tick [px] (core.speed): its bound over
        the latency and one tick; infinite without the guard."""
        return guard_bound(self.tick_bound[1], self.pixel_noise) / (self.latency + 1) if self.guard else np.inf

    @functools.cached_property
    def _shape_constants(self) -> tuple:
        """The spec as the compiled twist shaping takes it (core.speed.shaped), then the
        image's size [px]."""
        K_hat, K_hat_inv = (np.ascontiguousarray(a, dtype=float) for a in (self.K_hat, self.K_hat_inv))
        desired = np.ascontiguousarray((np.column_stack((self.m_desired, np.ones(self.n))) @ K_hat.T)[:, :2])
        bound = guard_bound(self.tick_bound[1], self.pixel_noise) if self.guard else np.inf
        max_twist = np.array(self.max_twist or (np.inf, np.inf), dtype=float)
        depths = np.ascontiguousarray(self.depths_desired, dtype=float)
        window = self.latency + 1
        shaping = (K_hat, K_hat_inv, desired, depths, self.period, bound, window, max_twist, self._max_acceleration)
        return shaping, float(self.bands.width), float(self.bands.height)

    @functools.cached_property
    def _safety_filter(self) -> SafetyFilter:
        """The CBF laws' QP, built once per spec (one per simulated servo, which a sweep
        builds in its worker; the program is neither shared between threads nor pickled)."""
        sets = 1 if self.max_acceleration is None else 2  # servo._filter: rows ahead of two motions
        return SafetyFilter(sets * ROWS_PER_POINT * len(self.m_desired), self.barrier.depth_scale)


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


# The estimate vector (Estimate names its parts). After the fixed part, each point: its
# pixel at the exposure (2n), its depth there (n, nan where unknown), whether it was
# seen (n: NOT_SEEN, CONSISTENT, or INCONSISTENT: seen, but not where the prediction and
# the fit put it; its pixel is then the prediction) and the pixel the frame gave it (2n,
# nan where not seen), which the next frame's gate also tries.
ESTIMATE = Layout(
    status=1,
    r=3,
    t_dir=3,
    parallax=1,
    residual=1,
    image_error=1,
    has_fit=1,
    fit_R=9,
    fit_t=3,
    fit_cost=1,
    exposure=1,
    stamp=1,
    fresh=1,
    t=3,
    pixels=(0, 2),
    depths=(0, 1),
    seen=(0, 1),
    measured=(0, 2),
    predicted=(0, 2),
)
# Where each part begins, as the kernels read them: the fixed part's offsets, and the
# points' parts (layout.Part, for layout.span).
_STATUS, _R, _T_DIR, _PARALLAX, _RESIDUAL, _IMAGE_ERROR = (
    getattr(ESTIMATE, name).fixed for name in ("status", "r", "t_dir", "parallax", "residual", "image_error")
)
_HAS_FIT, _FIT_R, _FIT_T, _FIT_COST = (
    getattr(ESTIMATE, name).fixed for name in ("has_fit", "fit_R", "fit_t", "fit_cost")
)
_EXPOSURE, _STAMP, _FRESH, _T_FULL, _POINTS = (
    getattr(ESTIMATE, name).fixed for name in ("exposure", "stamp", "fresh", "t", "pixels")
)
_PIXELS, _DEPTHS, _SEEN, _MEASURED = ESTIMATE.pixels, ESTIMATE.depths, ESTIMATE.seen, ESTIMATE.measured
_PREDICTED = ESTIMATE.predicted
_ESTIMATE_SIZE = ESTIMATE.total
NOT_SEEN, CONSISTENT, INCONSISTENT = 0, 1, 2


@numba.njit(cache=CACHE_KERNELS)
def estimate_size(n: int) -> int:
    return _ESTIMATE_SIZE.size_fixed + _ESTIMATE_SIZE.size_per_point * n


@dataclass(frozen=True)
class Estimate:
    """What the estimator hands the controller at a tick, named.

    As a vector (size(n)): [status, r (3), t_dir (3), parallax, residual_px, image_error],
    the warm start [has_fit, R_CW (9, row-major), t_dir (3), cost], [exposure [s]: when
    the controller takes the frame to have been exposed, its arrival less the latency it
    assumes (-inf: no frame yet); stamp [s]: the exposure time the frame carried; fresh
    (1: from a frame that arrived at this tick); t (3) [m] with the scale the desired
    depths give (zeros: unknown)], then each point's pixel (2n) [px] and depth (n) [m] at
    the exposure, whether it was seen (n: NOT_SEEN, CONSISTENT, INCONSISTENT) and the
    pixel the frame gave it (2n) [px] (nan: not seen; for a consistent point, its pixel).
    image_error is eq. (2) over the consistent points [normalised units], inf if none.
    warm_start: where the next frame's fit starts (this one's, or the prior if none).
    """

    pose: RelativePose
    image_error: float
    warm_start: EssentialFit | None
    pixels: np.ndarray  # (n, 2) [px] at the exposure
    seen: np.ndarray  # (n,) NOT_SEEN, CONSISTENT or INCONSISTENT
    depths: np.ndarray | None = None  # (n,) [m]; None: unknown
    exposure: float = 0.0  # [s], as the controller takes it
    fresh: bool = True
    stamp: float = 0.0  # [s], the exposure time the frame carried
    t: np.ndarray | None = None  # (3,) [m]; None: unknown
    measured: np.ndarray | None = None  # (n, 2) [px] as the frame gave them, nan where not seen; None: pixels
    predicted: np.ndarray | None = None  # (n, 2) [px] where the last frame and the motion put them; None: nowhere

    @staticmethod
    def size(n: int) -> int:
        return estimate_size(n)

    def as_vector(self) -> np.ndarray:
        p, fit, n = self.pose, self.warm_start, len(self.seen)
        r, t_dir = np.asarray(p.r, dtype=float), np.asarray(p.t_dir, dtype=float)
        x = _estimate_vector(n, int(p.status), r, t_dir, p.parallax, p.residual_px, self.image_error)
        if fit is not None:
            _set_warm_start(x, np.ascontiguousarray(fit.R_CW, dtype=float), np.asarray(fit.t_dir, float), fit.cost)
        x[_EXPOSURE], x[_STAMP], x[_FRESH] = self.exposure, self.stamp, float(self.fresh)
        x[_T_FULL : _T_FULL + 3] = 0.0 if self.t is None else self.t
        depths = np.full(n, np.nan) if self.depths is None else self.depths
        measured = (
            np.where((self.seen != NOT_SEEN)[:, None], self.pixels, np.nan) if self.measured is None else self.measured
        )
        predicted = np.full((n, 2), np.nan) if self.predicted is None else self.predicted
        x[_POINTS:] = np.concatenate(
            (np.ravel(self.pixels), depths, self.seen, np.ravel(measured), np.ravel(predicted))
        )
        return x

    @staticmethod
    def from_vector(x: np.ndarray) -> "Estimate":
        x = x.copy()  # the fields are views of this copy
        fit = None
        if x[_HAS_FIT] > 0.5:
            fit = EssentialFit(x[_FIT_R : _FIT_R + 9].reshape(3, 3), x[_FIT_T : _FIT_T + 3], float(x[_FIT_COST]))
        status, parallax, residual = EstimateStatus(int(x[_STATUS])), float(x[_PARALLAX]), float(x[_RESIDUAL])
        pose = RelativePose(status, x[_R : _R + 3], x[_T_DIR : _T_DIR + 3], parallax, residual, fit)
        pixels, depths, seen, measured, predicted = _points_of_estimate(x)
        t = x[_T_FULL : _T_FULL + 3]
        known = t[0] != 0.0 or t[1] != 0.0 or t[2] != 0.0
        exposure, fresh, stamp = float(x[_EXPOSURE]), bool(x[_FRESH] > 0.5), float(x[_STAMP])
        return Estimate(
            pose,
            float(x[_IMAGE_ERROR]),
            fit,
            pixels,
            seen.astype(int),
            depths,
            exposure,
            fresh,
            stamp,
            t if known else None,
            measured,
        )

    @staticmethod
    def unpack(rows: np.ndarray) -> dict:
        """The logged vectors (N, size(n)) as named arrays (the Trajectory's fields)."""
        n = ESTIMATE.points(rows.shape[1])
        return {
            "image_error": rows[:, _IMAGE_ERROR].copy(),
            "estimate_status": rows[:, _STATUS].astype(int),
            "estimate_residual": rows[:, _RESIDUAL].copy(),
            "r_estimate": rows[:, _R : _R + 3].copy(),
            "t_dir_estimate": rows[:, _T_DIR : _T_DIR + 3].copy(),
            "parallax": rows[:, _PARALLAX].copy(),
            "frame_exposure": rows[:, _STAMP].copy(),
            "frame_fresh": rows[:, _FRESH] > 0.5,
            "point_status": rows[:, _SEEN.slice(n)].astype(np.int8),
        }


def _points_of_estimate(x: np.ndarray):
    """(pixels (n, 2) [px], depths (n,) [m], seen (n,), measured (n, 2) [px], predicted
    (n, 2) [px]) of an estimate vector: views, not copies."""
    n = (x.shape[0] - _ESTIMATE_SIZE.size_fixed) // _ESTIMATE_SIZE.size_per_point
    (a, b), (c, d), (e, f), (g, h) = span(_PIXELS, n), span(_DEPTHS, n), span(_SEEN, n), span(_MEASURED, n)
    i, j = span(_PREDICTED, n)
    return x[a:b].reshape(n, 2), x[c:d], x[e:f], x[g:h].reshape(n, 2), x[i:j].reshape(n, 2)


_estimate_points = numba.njit(cache=CACHE_KERNELS)(_points_of_estimate)  # the same, in the kernels


@numba.njit(cache=CACHE_KERNELS)
def _estimate_vector(n, status, r, t_dir, parallax, residual, error) -> np.ndarray:
    """An estimate vector for n points without a warm start, frame or points."""
    x = np.zeros(estimate_size(n))
    x[_STATUS], x[_R : _R + 3], x[_T_DIR : _T_DIR + 3] = status, r, t_dir
    x[_PARALLAX], x[_RESIDUAL], x[_IMAGE_ERROR] = parallax, residual, error
    x[_EXPOSURE] = x[_STAMP] = -np.inf
    a, b = span(_DEPTHS, n)
    x[a:b] = np.nan
    a, b = span(_MEASURED, n)
    x[a:b] = np.nan
    a, b = span(_PREDICTED, n)
    x[a:b] = np.nan
    return x


@numba.njit(cache=CACHE_KERNELS)
def _set_warm_start(x, R_CW, t_dir, cost) -> None:
    x[_HAS_FIT], x[_FIT_R : _FIT_R + 9], x[_FIT_T : _FIT_T + 3], x[_FIT_COST] = 1.0, R_CW.ravel(), t_dir, cost


# The command vector: the twist, the mode, the estimate the twist was computed from, the
# factor the core scaled the law's twist by and what set it (core.speed), the time it was
# decided at, then the twists held before it (newest first; as achieved): COMMAND's
# parts, then 6 (history - 1) entries.
COMMAND = Layout(
    twist=6, mode=1, estimate=(_ESTIMATE_SIZE.size_fixed, _ESTIMATE_SIZE.size_per_point), scale=1, limit=1, time=1
)
_TWIST, _MODE, _USED = COMMAND.twist.fixed, COMMAND.mode.fixed, COMMAND.estimate.fixed
_SCALE, _LIMIT = COMMAND.scale, COMMAND.limit
_TIME, _HISTORY, COMMAND_ESTIMATE = COMMAND.time, COMMAND.total, COMMAND.estimate


@numba.njit(cache=CACHE_KERNELS)
def command_size(n: int, history: int) -> int:
    return span(_HISTORY, n)[1] + 6 * (history - 1)


class Command:
    """What the controller decides at a tick, as one vector (size(n, history)), the form
    its discrete state and its output hold: [twist [omega; v] (frame C) [rad/s; m/s] (6),
    mode (a Mode), the estimate vector it was computed from (Estimate.size(n)), the
    factor the core scaled the law's twist by and what set it (a core.speed limit: LAW,
    GUARD, BUDGET, STEP), the time of the tick [s], the twists of the history - 1 ticks
    before (newest first)]. The next
    tick's estimate starts from it: the twists say how the camera moved since the
    estimate's exposure. logged(n) entries, up to the time, are what a run records."""

    TWIST, MODE, ESTIMATE = _TWIST, _MODE, _USED  # where the twist, the mode and the estimate begin

    @staticmethod
    def size(n: int, history: int) -> int:
        return command_size(n, history)

    @staticmethod
    def logged(n: int) -> int:
        """The entries a run logs: the twist, the mode, the estimate and the twist's scaling."""
        return COMMAND.limit.slice(n).stop

    @staticmethod
    def initial(n: int, history: int, period: float) -> np.ndarray:
        """The command before the first tick: no twist, S1, no estimate (no frame, no
        warm start), decided a period before time 0."""
        x = np.zeros(command_size(n, history))
        x[_MODE], x[_SCALE.slice(n)] = S1, 1.0
        x[COMMAND.estimate.slice(n)] = _estimate_vector(n, 0, np.zeros(3), np.zeros(3), 0.0, 0.0, np.inf)
        x[COMMAND.time.slice(n)] = -period
        return x

    @staticmethod
    def split(x: np.ndarray) -> tuple[Mode, np.ndarray]:
        """(mode, twist [omega; v]) of a command vector."""
        return Mode(int(x[_MODE])), x[_TWIST : _TWIST + 6].copy()

    @staticmethod
    def unpack(rows: np.ndarray) -> dict:
        """The logged vectors (N, logged(n)) as named arrays (the Trajectory's fields)."""
        n = COMMAND.points(rows.shape[1] + 1)  # the logged entries are all but the time
        return {
            "state": rows[:, _MODE].astype(int),
            "omega": rows[:, _TWIST : _TWIST + 3].copy(),
            "v": rows[:, _TWIST + 3 : _TWIST + 6].copy(),
            "speed_factor": rows[:, _SCALE.slice(n)].ravel().copy(),
            "speed_limit": rows[:, _LIMIT.slice(n)].ravel().astype(np.int8),
            **Estimate.unpack(rows[:, COMMAND.estimate.slice(n)]),
        }


@numba.njit(cache=CACHE_KERNELS)
def command_vector(mode, twist, estimate, time, previous) -> np.ndarray:
    """The command vector of a mode, a twist, the estimate vector they came from and the
    tick's time [s], its history the previous command's twist and history, shifted."""
    x = np.empty(previous.shape[0])
    n = (estimate.shape[0] - _ESTIMATE_SIZE.size_fixed) // _ESTIMATE_SIZE.size_per_point
    time_at, history = span(_TIME, n)
    estimate_end = span(COMMAND_ESTIMATE, n)[1]
    x[_TWIST : _TWIST + 6], x[_MODE], x[_USED:estimate_end], x[time_at] = twist, mode, estimate, time
    x[estimate_end], x[estimate_end + 1] = 1.0, LAW  # the scale and the limit
    if x.shape[0] > history:
        x[history : history + 6] = previous[_TWIST : _TWIST + 6]
        x[history + 6 :] = previous[history : x.shape[0] - 6]
    return x


@numba.njit(cache=CACHE_KERNELS)
def _twists_since(command, n: int, since: float, until: float, period: float):
    """(known, twists (k, 6)): the twists held from time `since` to `until` [s], oldest
    first, from a command's twist (held from the command's time) and history. Not known
    when `since` is not finite or lies before the history."""
    time_at, history = span(_TIME, n)
    c = round(command[time_at] / period)  # the command's tick
    if not (since > -np.inf and since < np.inf):
        return False, np.zeros((0, 6))
    first, last = round(since / period), round(until / period)
    held = 1 + (command.shape[0] - history) // 6
    if last - 1 > c or first < c - held + 1:
        return False, np.zeros((0, 6))
    twists = np.empty((max(last - first, 0), 6))
    for j in range(first, last):
        if j == c:
            twists[j - first] = command[_TWIST : _TWIST + 6]
        else:
            row = history + 6 * (c - 1 - j)
            twists[j - first] = command[row : row + 6]
    return True, twists


def with_achieved(command: np.ndarray, achieved: np.ndarray | None) -> np.ndarray:
    """The previous tick's command with the twist the carrier achieved over that tick in
    place of the one it was told (None: the one told), so that the points are moved as
    the camera moved; its history holds the achieved twists of the ticks before."""
    if achieved is None:
        return command
    command = command.copy()
    command[_TWIST : _TWIST + 6] = achieved
    return command


def estimate(spec: ServoSpec, measurement: np.ndarray, command: np.ndarray, achieved=None) -> np.ndarray:
    """The estimate (Estimate.size(n)) from a measurement (3n + camera.STAMP) and the
    previous tick's command (Command): the twists held since (the one of the last tick as
    the carrier `achieved` it, with_achieved), and the estimate whose warm start and
    points they move (Command.initial: none)."""
    return _estimate(measurement, with_achieved(command, achieved), *spec._estimator_constants)


@numba.njit(cache=CACHE_KERNELS)
def _estimate(
    measurement,
    command,
    period,
    K_hat,
    K_hat_inv,
    m_desired_all,
    depths_desired,
    squared,
    K2,
    A,
    variance,
    angle_noise,
    chi2,
    prediction_gate,
    fit_gate,
    latency,
):
    n = m_desired_all.shape[0]
    time_at = span(_TIME, n)[0]
    prior = command[_USED : span(COMMAND_ESTIMATE, n)[1]]
    stamp, arrived = frame_stamp(measurement)
    if not arrived:  # no new frame: the last estimate, carried
        x = prior.copy()
        x[_FRESH] = 0.0
        return x
    # The frame arrives at this tick, a period after the prior command; the controller
    # takes it to have been exposed the latency it assumes before.
    exposure = command[time_at] + period - latency * period
    pixels, visible = split_measurement(measurement)
    # The camera's motion from the last frame's exposure to this one's, under the twists
    # held: the prior fit and the prior points are moved by it.
    known, twists = _twists_since(command, n, prior[_EXPOSURE], exposure, period)
    has_prior = known and prior[_HAS_FIT] > 0.5
    R_prior = np.ascontiguousarray(prior[_FIT_R : _FIT_R + 9]).reshape(3, 3)
    t_prior = np.ascontiguousarray(prior[_FIT_T : _FIT_T + 3])
    # The frame C turns by exp(omega dt) a tick, so R_CW and t_dir turn by its inverse.
    # The translation's own effect on t_dir needs |t|, and is left to the refinement.
    for j in range(twists.shape[0]):
        R_turn = rotation_exp(-period * twists[j, :3])
        R_prior, t_prior = product_3x3(R_turn, R_prior), R_turn @ t_prior
    prior_pixels, prior_depths, prior_seen, prior_measured, _ = _estimate_points(prior)
    predicted = np.full((n, 2), np.nan)
    predicted_depths = np.full(n, np.nan)
    flagged, tracked = prior_seen == INCONSISTENT, predicted
    if known:
        X = camera_motion(twists, period)
        predicted, predicted_depths = move_points(prior_pixels, prior_depths, X, K_hat, K_hat_inv)
        if flagged.any():  # where its own last measurement moves to
            tracked = move_points(prior_measured, prior_depths, X, K_hat, K_hat_inv)[0]
    # The gate: a point seen where its prediction does not put it is a candidate for a
    # wrong match; one without a prediction is judged by the fit alone. A point flagged
    # at the last frame is a candidate again where its last measurement moves to, too: a
    # wrong match is drawn anew at each frame, and the prediction of a point left out of
    # the fit may have drifted from it. Two views of one point a tick apart differ by the
    # noise and the depth's error over one tick: the fit's gate.
    has_prediction = predicted_depths > 0.0
    frame_prediction = np.full((n, 2), np.nan)  # where the last frame and the motion put each point
    for i in range(n):
        if has_prediction[i]:
            frame_prediction[i] = predicted[i]
    candidates = visible.copy()
    for i in range(n):
        if visible[i] and has_prediction[i]:
            du, dv = pixels[i, 0] - predicted[i, 0], pixels[i, 1] - predicted[i, 1]
            candidates[i] = du * du + dv * dv <= prediction_gate * prediction_gate
            if flagged[i] and not candidates[i]:
                du, dv = pixels[i, 0] - tracked[i, 0], pixels[i, 1] - tracked[i, 1]
                candidates[i] = du * du + dv * dv <= fit_gate * fit_gate
    # Tracking, while the last frame is recent; a fit from scratch once it is not. While
    # tracking, a point that failed the gate enters the fit where it was predicted: with
    # one of 8 points left out, the essential matrix is all but undetermined in some
    # directions, and the noise alone would move the fit far off.
    tracking = known and twists.shape[0] <= STALE_TICKS
    imputed = visible & ~candidates & has_prediction & tracking
    fit_pixels = pixels.copy()
    fit_pixels[imputed] = predicted[imputed]
    status, r, t_dir, parallax, residual, has_fit, R, t, cost, consistent = _fit(
        fit_pixels,
        candidates,
        imputed,
        visible,
        has_prediction,
        m_desired_all,
        K_hat_inv,
        K2,
        A,
        variance,
        angle_noise,
        chi2,
        tracking,
        has_prior,
        R_prior,
        t_prior,
        prior[_FIT_COST],
        fit_gate,
    )
    consistent &= ~imputed
    if status == _TOO_FEW_POINTS and prior[_EXPOSURE] > -np.inf:
        x = prior.copy()  # too few consistent points to act on: as a frame that did not arrive
        x[_FRESH] = 0.0
        return x
    # A degenerate view (no pose) is still a frame: its points, as the gate judged them,
    # serve the laws on the image alone; the laws on the pose hold.
    m = normalize_visible(pixels, consistent, K_hat_inv)
    error = image_error(m, m_desired_all[consistent], squared) if m.shape[0] > 0 else np.inf
    x = _estimate_vector(n, status, r, t_dir, parallax, residual, error)
    if has_fit:
        _set_warm_start(x, R, t, cost)
    elif has_prior:
        _set_warm_start(x, R_prior, t_prior, prior[_FIT_COST])
    x[_EXPOSURE], x[_STAMP], x[_FRESH] = exposure, stamp, 1.0
    # Where each point was at the exposure, and its depth: the consistent ones as seen, at
    # the depths the desired view and the rotation give; the others as predicted.
    t_full, R_CW = np.zeros(3), np.eye(3)
    depths = np.full(n, np.nan)
    if status == _OK or status == _NO_TRANSLATION or status == _HOMOGRAPHY:
        R_CW = R if status == _OK else rotation_exp(r)
        t_full, seen_depths = depths_from_pose(m, m_desired_all[consistent], depths_desired[consistent], R_CW)
        depths[consistent] = seen_depths
    x[_T_FULL : _T_FULL + 3] = t_full
    if t_full.any() and not visible.all():
        # The points not seen where the fit puts them: a prediction that does not drift
        # however long they stay unseen. A point seen but flagged (a wrong match, most
        # likely for one frame) stays where its last view moves to, as it entered the
        # fit: the fit's own placing of one of 8 points can be several pixels off.
        modelled, modelled_depths = reproject(R_CW, t_full, m_desired_all, depths_desired, K_hat)
        for i in range(n):
            if not visible[i]:
                predicted[i], predicted_depths[i] = modelled[i], modelled_depths[i]
    points_pixels, points_depths, points_seen, points_measured, points_predicted = _estimate_points(x)
    points_predicted[:] = frame_prediction
    for i in range(n):
        if visible[i]:
            points_measured[i] = pixels[i]
        if consistent[i]:
            points_pixels[i] = pixels[i]
            points_depths[i] = depths[i]
            points_seen[i] = CONSISTENT
        elif visible[i] and not predicted_depths[i] > 0.0:  # inconsistent, and no prediction: as seen
            points_pixels[i] = pixels[i]
            points_seen[i] = INCONSISTENT
        else:
            points_pixels[i] = predicted[i]
            points_depths[i] = predicted_depths[i]
            points_seen[i] = INCONSISTENT if visible[i] else NOT_SEEN
    return x


REFITS = 3  # fits again without the points the last fit did not explain, at most
STALE_TICKS = 3  # a last frame more periods before than this is not tracked from: a fit from scratch


@numba.njit(cache=CACHE_KERNELS)
def _fit(
    pixels,
    candidates,
    imputed,
    visible,
    has_prediction,
    m_desired_all,
    K_hat_inv,
    K2,
    A,
    variance,
    angle_noise,
    chi2,
    tracking,
    has_prior,
    R_prior,
    t_prior,
    cost_prior,
    fit_gate,
):
    """The pose and the consistent points. While tracking (the last frame is recent):
    _fit_consistent on the candidates and the imputed points (those that failed the gate,
    at their predicted pixels), or, when the prediction gate left too few candidates,
    none (TOO_FEW_POINTS: the frame is not acted on, as one that did not arrive: wrong
    matches, most likely). Otherwise a fit from scratch on every visible point, kept only
    when it explains all of them, or all but one without it (else TOO_FEW_POINTS)."""
    zero = np.zeros(3)
    if tracking:
        if candidates.sum() < (MIN_TRACKED_POINTS if has_prior else MIN_POINTS):
            return _TOO_FEW_POINTS, zero, zero, 0.0, 0.0, False, np.eye(3), zero, 0.0, candidates
        fitted_on, predicted, warm = candidates | imputed, has_prediction, has_prior
    else:
        fitted_on, predicted, warm = visible, np.zeros(pixels.shape[0], np.bool_), False
    fitted = _fit_consistent(
        pixels,
        fitted_on,
        visible,
        predicted,
        m_desired_all,
        K_hat_inv,
        K2,
        A,
        variance,
        angle_noise,
        chi2,
        warm,
        R_prior,
        t_prior,
        cost_prior,
        fit_gate,
    )
    if tracking:
        return fitted
    status, r, _, _, _, _, R, t, _, consistent = fitted
    if status == _TOO_FEW_POINTS or status == _DEGENERATE:
        return fitted
    m_all = normalize_visible(pixels, np.ones(pixels.shape[0], np.bool_), K_hat_inv)
    explained = consistent & (np.abs(model_residuals(status, r, R, t, m_all, m_desired_all, K2, A)) <= fit_gate)
    if explained.sum() == consistent.sum() and consistent.sum() >= visible.sum() - 1:
        return fitted
    return _TOO_FEW_POINTS, zero, zero, 0.0, 0.0, False, np.eye(3), zero, 0.0, explained


@numba.njit(cache=CACHE_KERNELS)
def _fit_consistent(
    pixels,
    candidates,
    visible,
    has_prediction,
    m_desired_all,
    K_hat_inv,
    K2,
    A,
    variance,
    angle_noise,
    chi2,
    has_prior,
    R_prior,
    t_prior,
    cost_prior,
    fit_gate,
):
    """The pose from the candidate points, and the consistent points: the candidates that
    passed the prediction gate, and those without a prediction that the fit explains to
    within fit_gate [px]; fitted again on those while they change (REFITS at most).
    Without a warm start, a fit that one point spoils is done again without each point in
    turn (estimation.without_one_outlier), and the best one is the warm start of the fit
    on the rest."""
    n = pixels.shape[0]
    m_all = normalize_visible(pixels, np.ones(n, np.bool_), K_hat_inv)
    consistent = candidates
    fitted = relative_pose(
        m_all[consistent],
        m_desired_all[consistent],
        K2,
        A,
        variance,
        angle_noise,
        chi2[consistent.sum()],
        has_prior,
        R_prior,
        t_prior,
        cost_prior,
    )
    for attempt in range(REFITS + 1):
        status, r, t_dir, parallax, residual, has_fit, R, t, cost = fitted
        if status == _TOO_FEW_POINTS or status == _DEGENERATE:
            return fitted + (consistent,)
        if has_prior and has_prediction[candidates].all():  # each candidate passed its prediction's gate
            return fitted + (consistent,)
        e = model_residuals(status, r, R, t, m_all, m_desired_all, K2, A)
        explained = np.abs(e) <= fit_gate
        kept = candidates & (has_prediction | explained)
        if attempt == 0 and not has_prior and not explained[candidates].all():
            found, R_start, t_start, without = without_one_outlier(
                m_all, m_desired_all, candidates, K2, A, angle_noise, fit_gate
            )
            if found:  # the others, from the fit without the outlier
                kept, has_prior, R_prior, t_prior, cost_prior = without, True, R_start, t_start, np.inf
        if (kept == consistent).all() or attempt == REFITS:
            return fitted + (consistent,)
        if kept.sum() < (MIN_TRACKED_POINTS if has_prior else MIN_POINTS):
            return fitted + (consistent,)
        consistent = kept
        fitted = relative_pose(
            m_all[consistent],
            m_desired_all[consistent],
            K2,
            A,
            variance,
            angle_noise,
            chi2[consistent.sum()],
            has_prior,
            R_prior,
            t_prior,
            cost_prior,
        )
    return fitted + (consistent,)


def initial_memory(spec: ServoSpec) -> np.ndarray:
    """The law's memory vector before the first tick."""
    return spec.servo_law.first_memory(spec.n, spec.params)


def control(
    spec: ServoSpec,
    memory: np.ndarray,
    estimate: np.ndarray,
    command: np.ndarray,
    time: float,
    achieved: np.ndarray | None = None,
    carrier_follows: bool = True,
):
    """One control decision at `time` [s]: (command, next memory) from the law's memory
    vector, the tick's estimate vector and the previous command (its twists, the last one
    as the carrier `achieved` it: with_achieved); the command (Command) holds the mode,
    the twist, that estimate, the time and the history.

    The estimate is brought forward from its frame's exposure to `time` (brought_forward): the
    points and the pose move by the twists held since. A frame older than the latency
    and the frame timeout together, or none at all, is no frame: the view is not fresh,
    and the laws HOLD. The law (spec.servo_law) steps on that view; a law servoing (S1
    or TERMINAL) below the stop threshold is CONVERGED. A carrier that no longer follows
    (carrier_follows False) is told to stay: HOLD and no twist.

    The switching law (laws.switching) treats a missing point last seen in the bands as
    escaping: it backs off (S3, which needs no pose estimate) until the point returns,
    for at most max_retreat seconds, after which it is given up. A missing point last
    seen inside A0, or given up, is occluded: left out, the servo going on with the
    visible points (holding if too few remain for an estimate). The other laws leave
    every missing point out. A point seen where it was not predicted (a wrong match)
    counts for Table I where it was predicted, and not for the estimate and the laws.

    The CBF laws pass their law's twist through the safety filter (core.barrier):
    FILTERED when it changed the twist (CONVERGED stays), FALLBACK (backward motion, law
    (5)) when its QP has no solution.

    Every law's twist is then shaped alike (core.speed): scaled by one factor, for the
    guard of assumption 1, the budget (spec.max_twist) and the speed (spec.fastest), then
    blended from the last one told at spec.max_acceleration (the mode switches at once,
    the twist blends) and guarded again.
    """
    told = command[_TWIST : _TWIST + 6].copy()
    command = with_achieved(command, achieved)
    law = spec.servo_law
    if law.tick is not None and spec.barrier is None:  # the same, compiled in one kernel
        result, memory = law.tick(spec, spec.params, memory, estimate, command, time, told)
    else:
        view = law_view(spec, estimate, command, time)
        mode, twist, memory = law.step(spec, spec.params, view, memory)
        mode, twist = settled(mode, view.error, spec.stop_threshold), np.asarray(twist, dtype=float)
        shaping = (estimate, command, (view.pixels, view.depths, view.fresh, time), *spec._shape_constants)
        if spec.barrier is not None and carrier_follows:
            if spec.fastest:  # the filter takes the twist at the speed it will be sent at
                twist = twist * window_factor(twist, *shaping)
            mode, twist = _filter(spec, mode, twist, view)
        result = command_vector(mode, twist, estimate, time, command)
        shape_command(result, told, spec.fastest and spec.barrier is None, *shaping)
    if not carrier_follows:
        result[_MODE], result[_TWIST : _TWIST + 6] = _HOLD, 0.0
    return result, memory


@numba.njit(cache=CACHE_KERNELS)
def _window(estimate, previous, view, constants, width, height):
    """(moved (m, n, 2) [px], kept (n,), consistent (n,)): each point's motion to where the
    view puts it now from each of its m places since its frame's exposure (where the
    estimate put it then, then after each twist held since, in the previous command);
    the points in view now, which the guard keeps there (none without a fresh view); and
    those the image error counts."""
    pixels, depths, fresh, time = view
    K_hat, K_hat_inv, period = constants[0], constants[1], constants[4]
    n = pixels.shape[0]
    exposed, exposed_depths, seen, _, _ = _estimate_points(estimate)
    known, twists = _twists_since(previous, n, estimate[_EXPOSURE], time, period)
    places = np.empty((twists.shape[0] + 1 if known else 1, n, 2))
    places[0] = exposed
    at = exposed_depths.copy()
    for j in range(places.shape[0] - 1):
        X = camera_motion(twists[j : j + 1], period)
        places[j + 1], at = move_points(places[j], at, X, K_hat, K_hat_inv)
    moved = np.empty_like(places)
    for j in range(places.shape[0]):
        moved[j] = pixels - places[j]
    inside = border_distance(pixels, width, height) >= 0.0
    finite = np.isfinite(places[:, :, 0]).sum(axis=0) + np.isfinite(places[:, :, 1]).sum(axis=0) == 2 * len(places)
    kept = inside & finite & ~(depths <= 0.0) & fresh
    return moved, kept, (seen == CONSISTENT) & kept


@numba.njit(cache=CACHE_KERNELS)
def window_factor(twist, estimate, previous, view, constants, width, height) -> float:
    """speed fastest's factor of a twist [omega; v] (frame C) on the view (core.speed)."""
    moved, kept, consistent = _window(estimate, previous, view, constants, width, height)
    pixels, depths = view[0], view[1]
    return speed_factor(np.ascontiguousarray(twist), moved, pixels, depths, kept, consistent, True, constants)[0]


@numba.njit(cache=CACHE_KERNELS)
def shape_command(command, told, fastest, estimate, previous, view, constants, width, height) -> None:
    """The command vector's twist shaped in place (core.speed.shaped), with its factor and
    limit: from the law's twist, the last twist told (6), the estimate and the previous
    command (its twists since the estimate's exposure), and the view's (pixels (n, 2)
    [px], depths (n,) [m], fresh, time [s]) now."""
    moved, kept, consistent = _window(estimate, previous, view, constants, width, height)
    pixels, depths = view[0], view[1]
    twist = np.ascontiguousarray(command[_TWIST : _TWIST + 6])
    shaped_twist, factor, limit = shaped(twist, told, moved, pixels, depths, kept, consistent, fastest, constants)
    at = span(_SCALE, pixels.shape[0])[0]
    command[_TWIST : _TWIST + 6], command[at], command[at + 1] = shaped_twist, factor, limit


@numba.njit(cache=CACHE_KERNELS)
def settled(mode: int, error: float, stop_threshold: float) -> int:
    """The mode of a law at the tick: CONVERGED for a law servoing (S1 or TERMINAL) whose
    image error [normalised units] is below the stop threshold, else its own."""
    return _CONVERGED if (mode == _S1 or mode == _TERMINAL) and error < stop_threshold else mode


def law_view(spec: ServoSpec, estimate: np.ndarray, command: np.ndarray, time: float) -> View:
    """The View a law steps on at `time` [s]: the estimate vector brought forward over the
    twists of the command (with_achieved) since its frame's exposure."""
    fresh, pixels, visible, consistent, r, t_dir, t, error, depths, predicted = brought_forward(
        estimate, command, time, *spec._view_constants
    )
    status, parallax = int(estimate[_STATUS]), float(estimate[_PARALLAX])
    motion = command[_TWIST : _TWIST + 6].copy()
    return View(
        time, fresh, pixels, visible, consistent, depths, r, t_dir, t, parallax, error, status, motion, predicted
    )


@numba.njit(cache=CACHE_KERNELS)
def brought_forward(estimate, command, time, period, K_hat, K_hat_inv, m_desired, squared, max_age):
    """The estimate brought forward to `time` [s]: (fresh enough, pixels (n, 2) [px] of
    the points now, seen (n,, consistent or not), consistent (n,), r, t_dir, t [m]
    (zeros: unknown), image error, depths (n,) [m] now, predicted (n, 2) [px]: where the
    frame before it and the motion since put each point, now; nan: nowhere). A frame
    exposed `age` ticks before is moved by the twists held over those ticks (prediction:
    the rotation exactly, the translation at each point's estimated depth; the pose by the
    same motion, its translation scaled by the desired depths). Not fresh enough when
    there is no frame, or it is older than max_age ticks: nothing seen."""
    n = m_desired.shape[0]
    pixels, depths, seen, _, predicted = _estimate_points(estimate)
    pixels, predicted = pixels.copy(), predicted.copy()
    r, t_dir = estimate[_R : _R + 3].copy(), estimate[_T_DIR : _T_DIR + 3].copy()
    t_full = estimate[_T_FULL : _T_FULL + 3].copy()
    error = estimate[_IMAGE_ERROR]
    exposure = estimate[_EXPOSURE]
    consistent = seen == CONSISTENT
    visible = seen != NOT_SEEN
    age = round((time - exposure) / period) if exposure > -np.inf else max_age + 1
    known, twists = _twists_since(command, n, exposure, time, period)
    if age > max_age or not known:
        return False, pixels, np.zeros(n, np.bool_), consistent, r, t_dir, t_full, error, depths, predicted
    if age > 0:
        X = camera_motion(twists, period)
        predicted = move_points(predicted, depths, X, K_hat, K_hat_inv)[0]
        pixels, depths = move_points(pixels, depths, X, K_hat, K_hat_inv)
        status = int(estimate[_STATUS])
        scaled = t_full.any()
        R_now, t_now = forward_pose(rotation_exp(r), t_full if scaled else t_dir, X)
        r = rotation_log(R_now)
        if scaled:
            t_full = t_now
        if status == _OK:
            t_dir = unit(t_now) if scaled else np.ascontiguousarray(X[:, :3].T) @ t_dir
        m = normalize_visible(pixels, consistent, K_hat_inv)
        error = image_error(m, m_desired[consistent], squared) if m.shape[0] > 0 else np.inf
    return True, pixels, visible, consistent, r, t_dir, t_full, error, depths, predicted


def _filter(spec: ServoSpec, mode: int, nominal: np.ndarray, view: View) -> tuple:
    """(mode, twist [omega; v] (frame C) [rad/s; m/s]) after the safety filter, from the
    law's mode and nominal twist (HOLD's zero twist too) and the tick's view. The nominal
    ones if the twist meets every row; at the goal (CONVERGED) the mode stays, whatever
    the filter does. Otherwise FILTERED and the QP's twist, or FALLBACK and law (5),
    backward motion, which moves every point towards the principal point at any depth.
    With spec.max_acceleration, the rows are those of the points where the camera's
    present motion will have carried them once blended to rest, and those where the
    nominal twist would (prediction.ahead, as Table I sees them): the filter acts early
    enough for the blend, and keeps acting while the blend toward the nominal twist goes on."""
    rows = (spec.K_hat, spec.K_hat_inv, spec.bands.width, spec.bands.height, spec.barrier)
    visible = view.visible.astype(np.float64)
    if spec.max_acceleration is None:
        A, lower = barrier_rows(np.concatenate((view.pixels.ravel(), visible)), *rows)
    else:
        parts = []
        for twist in (view.motion, nominal):
            seen_ahead = ahead(view.pixels, view.depths, twist, spec._max_acceleration, spec.K_hat, spec.K_hat_inv)
            parts.append(barrier_rows(np.concatenate((seen_ahead.ravel(), visible)), *rows))
        A, lower = np.vstack([a for a, _ in parts]), np.concatenate([b for _, b in parts])
    if shortfall(A, lower, nominal) == 0.0:
        return mode, nominal
    twist = spec._safety_filter.solve(nominal, A, lower)
    if twist is None:
        return _FALLBACK, pose_twist(S3, view.r, view.t_dir, 0.0, view.error, spec.gains)
    return (mode if mode == _CONVERGED else _FILTERED), twist


_S1, _CONVERGED, _HOLD, _TERMINAL = int(Mode.S1), int(Mode.CONVERGED), int(Mode.HOLD), int(Mode.TERMINAL)
_FILTERED, _FALLBACK = int(Mode.FILTERED), int(Mode.FALLBACK)
_OK, _NO_TRANSLATION, _HOMOGRAPHY = (int(EstimateStatus[name]) for name in ("OK", "NO_TRANSLATION", "HOMOGRAPHY"))
_TOO_FEW_POINTS, _DEGENERATE = int(EstimateStatus.TOO_FEW_POINTS), int(EstimateStatus.DEGENERATE)


class ServoCore:
    """The servo stepped outside a Diagram: the same two halves of a tick, with their
    memories kept here (in a Diagram, they are the systems' discrete state), and a clock
    that advances a period at each step."""

    def __init__(self, spec: ServoSpec):
        self.spec = spec
        self.command = Command.initial(spec.n, spec.history, spec.period)
        self.memory = initial_memory(spec)
        self.time = 0.0

    def advance(
        self,
        pixels: np.ndarray,
        visible: np.ndarray,
        exposure: float | None = None,
        arrived: bool = True,
        achieved: np.ndarray | None = None,
        carrier_follows: bool = True,
    ):
        """One tick on measured pixels (n, 2) [px] and the visibility mask (n,) of a frame
        exposed at `exposure` [s] (default: now), or on no frame (arrived False), the
        previous twist having moved the camera for one period (or the twist `achieved`
        instead, [omega; v] in C), as the Diagram's two systems run it (estimate, then
        control): the estimate vector (Estimate.size(n)); the command is `self.command`."""
        n = self.spec.n
        measurement = np.empty(3 * n + STAMP)
        measurement[: 2 * n], measurement[2 * n : 3 * n] = np.ravel(pixels), visible
        measurement[3 * n :] = self.time if exposure is None else exposure, arrived
        est = estimate(self.spec, measurement, self.command, achieved)
        self.command, self.memory = control(
            self.spec, self.memory, est, self.command, self.time, achieved, carrier_follows
        )
        self.time = (round(self.time / self.spec.period) + 1) * self.spec.period
        return est

    def step(self, pixels: np.ndarray, visible: np.ndarray, exposure: float | None = None, arrived: bool = True):
        """`advance` of a carrier that does what it is told, named: (mode, twist [omega; v],
        estimate)."""
        est = self.advance(pixels, visible, exposure, arrived)
        return *Command.split(self.command), Estimate.from_vector(est)
