"""The switching law of Chesi et al. (T-RO 2004): Table I on where the points are and
where the camera's motion carries them, with the band hysteresis, the dwell, the backward
motion for a point that left the image and the optional terminal phase.

Its parameters are the controller's own keys (rotation_threshold, hysteresis, dwell,
max_retreat, terminal_error), as in the paper's scenarios; the gains are the
controller's.
"""

import math
from dataclasses import dataclass

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.camera import border_distance, normalize_visible
from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.law import Law, View
from drake_vs.core.prediction import ahead
from drake_vs.core.servo import COMMAND, ESTIMATE, brought_forward, command_vector, settled, shape_command
from drake_vs.core.speed import tick_motion
from drake_vs.core.switching import (
    S1,
    S2R,
    S2T,
    S3,
    Gains,
    ImageBands,
    Mode,
    a0_edge,
    blend_fraction,
    ibvs_twist,
    point_zones,
    pose_twist,
    restriction,
    switching_mode,
)

_HOLD, _TERMINAL = int(Mode.HOLD), int(Mode.TERMINAL)
_STATUS, _PARALLAX, _TWIST = ESTIMATE.status.fixed, ESTIMATE.parallax.fixed, COMMAND.twist.fixed
_TOO_FEW_POINTS, _DEGENERATE = int(EstimateStatus.TOO_FEW_POINTS), int(EstimateStatus.DEGENERATE)


@dataclass(frozen=True)
class SwitchingParams:
    """Table I's constants, from the controller's keys."""

    rotation_threshold: float  # |r| below which S1 is used with points in A1 [rad]
    hysteresis: float  # a state is left once the points are this far past a band edge [px]
    dwell_ticks: int  # shortest stay in a state before a switch that restricts no more [ticks]
    retreat_ticks: int  # longest backward motion waiting for a missing point [ticks]
    terminal_error: float  # image error below which IBVS finishes inside A0; 0: never


def params(scenario, _section) -> SwitchingParams:
    c = scenario.controller
    return SwitchingParams(
        float(c.rotation_threshold),
        float(c.hysteresis),
        round(c.dwell / c.period),
        round(c.max_retreat / c.period),
        float(c.terminal_error),  # a number: servo_spec resolves `auto` (scenario.quantities.terminal_error)
    )


@dataclass(frozen=True)
class Memory:
    """The law's memory between ticks, named.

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
    def size(n: int) -> int:
        return 3 + 3 * n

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
    """(state, held, retreat, last_margin, zones, given_up) of a memory vector."""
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


def constants(spec, p: SwitchingParams) -> tuple:
    """What the compiled step takes besides the view: the spec's intrinsics estimate, goal
    view, bands, gains and acceleration bound; the period [s], the guard's pace [px a
    tick], the fit's gate [px] (a seen point farther from its prediction is suspect); and
    Table I's constants."""
    spec_part = (spec.K_hat, spec.K_hat_inv, spec.m_desired, spec.depths_desired, spec._bands, spec._gains)
    return (
        *spec_part,
        spec._max_acceleration,
        spec.period,
        spec.pace,
        spec.gates[1],
        p.rotation_threshold,
        p.hysteresis,
        p.dwell_ticks,
        p.retreat_ticks,
        p.terminal_error,
    )


# A blended S2 state's other component may take back at most this share of the inward
# motion its own gives each point (at the estimated depths): the points outside A0 still
# move toward it with a depth off by up to 1 / (1 - share), a factor of 2 ...
BLEND_SHARE = 0.5
# ... and move a point toward a side by at most this fraction of its room beyond A0's edge
# in a tick: a point nears the edge no faster than that room shrinks by a fifth a tick.
BLEND_RATE = 0.2


@numba.njit(cache=CACHE_KERNELS)
def back_in_bands(pixels, depths, fallback_depths, twist, ticks, period, pace, edge, bands, K_hat, K_hat_inv) -> bool:
    """Whether the law's twist [omega; v] (frame C), held for `ticks` ticks of `period` [s]
    with its fastest point at most `pace` px a tick (the guard's), carries a point at
    pixels (n, 2) [px] (depths (n,) [m], fallback_depths where unknown) nearer the border
    than `edge` [px], to first order. The law's own twist, whatever the speed: speed
    fastest runs the same way, faster, and switches where the paper's speed would."""
    motion = tick_motion(pixels, depths, fallback_depths, twist, period, K_hat, K_hat_inv)
    fastest = 0.0
    for i in range(motion.shape[0]):
        fastest = max(fastest, math.sqrt(motion[i, 0] ** 2 + motion[i, 1] ** 2))
    scale = float(ticks) * (min(1.0, pace / fastest) if fastest > 0.0 else 1.0)
    return bool((border_distance(pixels + scale * motion, bands.width, bands.height) < edge).any())


def step(spec, p: SwitchingParams, view: View, memory: np.ndarray):
    """Table I's state and twist (servo.control describes the missing points' rules)."""
    seen = (view.fresh, view.pixels, view.visible, view.consistent, view.depths, view.predicted, view.r, view.t_dir)
    return _step(memory, *seen, view.parallax, view.error, view.status, view.motion, constants(spec, p))


@numba.njit(cache=CACHE_KERNELS)
def _step(
    memory, fresh, pixels, visible, consistent, depths, predicted, r, t_dir, parallax, error, status, motion, constants
):
    K_hat, K_hat_inv, m_desired, depths_desired, bands, gains, max_acceleration = constants[:7]
    period, pace, suspect_px = constants[7:10]
    rotation_threshold, hysteresis, dwell_ticks, retreat_ticks, terminal_error = constants[10:]
    bands = ImageBands(bands[0], bands[1], bands[2], bands[3])
    gains = Gains(gains[0], gains[1], gains[2], gains[3])
    last_state, held, retreat, last_margin, last_zones, given_up = _memory_parts(memory)
    # Table I sees each point where the camera's present motion, blended to rest at the
    # acceleration bound, will have carried it: a switch is decided early enough for the
    # blend to end inside the band.
    seen_ahead = ahead(pixels, depths, motion, max_acceleration, K_hat, K_hat_inv)
    # A missing point is where the estimate predicts it, else where it was last seen. A
    # seen point farther from where the frame before put it than the noise and the
    # prediction explain (the fit's gate) counts at the nearer the border of the two: a
    # wrong match the gate let through may put it well inside A0 while it is in the bands.
    distances = border_distance(seen_ahead, bands.width, bands.height)
    suspect = np.sqrt(((pixels - predicted) ** 2).sum(axis=1)) > suspect_px  # nan (no prediction): False
    if suspect.any():
        predicted_ahead = ahead(predicted, depths, motion, max_acceleration, K_hat, K_hat_inv)
        nearer = np.minimum(distances, border_distance(predicted_ahead, bands.width, bands.height))
        distances = np.where(suspect, nearer, distances)
    margins = np.where(visible | (distances > -np.inf), distances, last_margin)
    zones = np.where(visible, point_zones(margins, last_zones, bands, hysteresis), last_zones)
    escaping = ~visible & (last_margin < a0_edge(bands)) & ~given_up
    given_up = given_up & ~visible
    if escaping.any() and retreat >= retreat_ticks:
        given_up |= escaping
        escaping[:] = False
    if not fresh:  # no frame, or too old a one: nothing to act on
        state, mode, twist = S1, _HOLD, np.zeros(6)
        escaping[:] = False
    elif escaping.any() and visible.any():
        state = mode = S3
        twist = pose_twist(S3, r, t_dir, parallax, error, gains)
    elif status == _TOO_FEW_POINTS or status == _DEGENERATE:
        state, mode, twist = S1, _HOLD, np.zeros(6)
    else:
        # Table I, keeping the last state for at least the dwell unless Table I asks for
        # a more restrictive one (S3 is never delayed). Every point seen counts, a wrong
        # match where it was predicted.
        near = zones[visible]
        m_seen = normalize_visible(seen_ahead, visible, K_hat_inv)
        state = switching_mode(
            seen_ahead[visible], m_seen, near, r, t_dir, bands, K_hat, rotation_threshold, hysteresis
        )
        relaxes = restriction(state) <= restriction(last_state)
        if state != last_state and relaxes and held < dwell_ticks:
            state = last_state
        at = seen_ahead[visible], depths[visible], depths_desired[visible]
        if state != last_state and restriction(state) < restriction(last_state):
            relaxed = pose_twist(state, r, t_dir, parallax, error, gains)
            edge = a0_edge(bands) if state == S1 else bands.outer
            if back_in_bands(*at, relaxed, dwell_ticks, period, pace, edge, bands, K_hat, K_hat_inv):
                state = last_state
        mode = state
        if state == S1 and (near == 0).all() and error < terminal_error:
            mode = _TERMINAL
            m = normalize_visible(pixels, consistent, K_hat_inv)
            twist = ibvs_twist(m, m_desired[consistent], depths_desired[consistent], gains.image)
        elif state == S2R or state == S2T:
            own = pose_twist(state, r, t_dir, parallax, error, gains)
            other = pose_twist(S2T if state == S2R else S2R, r, t_dir, parallax, error, gains)
            pixels_at, depths_at, fallback = at
            by_own = tick_motion(pixels_at, depths_at, fallback, own, period, K_hat, K_hat_inv)
            by_other = tick_motion(pixels_at, depths_at, fallback, other, period, K_hat, K_hat_inv)
            share = blend_fraction(pixels_at, by_own, by_other, bands, BLEND_SHARE, BLEND_RATE)
            twist = own + share * other
        else:
            twist = pose_twist(state, r, t_dir, parallax, error, gains)
    retreat = retreat + 1 if escaping.any() else 0
    held = held + 1 if state == last_state else 0
    return mode, twist, _memory_vector(state, held, retreat, margins, zones, given_up.astype(np.float64))


def tick(spec, p: SwitchingParams, memory, estimate, command, time, told):
    """servo.control's view, step, settled, command vector and shaping in one kernel: the
    same values (a test replays both)."""
    shaping = (spec.fastest, *spec._shape_constants)
    return _tick(
        memory, estimate, command, time, told, spec._view_constants, constants(spec, p), spec.stop_threshold, shaping
    )


@numba.njit(cache=CACHE_KERNELS)
def _tick(memory, estimate, command, time, told, view_constants, constants, stop_threshold, shaping):
    fresh, pixels, visible, consistent, r, t_dir, _, error, depths, predicted = brought_forward(
        estimate, command, time, *view_constants
    )
    status, parallax, motion = int(estimate[_STATUS]), estimate[_PARALLAX], command[_TWIST : _TWIST + 6].copy()
    seen = (fresh, pixels, visible, consistent, depths, predicted, r, t_dir)
    mode, twist, memory = _step(memory, *seen, parallax, error, status, motion, constants)
    result = command_vector(settled(mode, error, stop_threshold), twist, estimate, time, command)
    fastest, shape_constants, width, height = shaping
    shape_command(
        result, told, fastest, estimate, command, (pixels, depths, fresh, time), shape_constants, width, height
    )
    return result, memory


LAW = Law(
    "switching",
    step,
    params=params,
    memory_size=lambda n, _params: Memory.size(n),
    initial_memory=lambda n, _params: Memory.initial(n),
    tick=tick,
)
