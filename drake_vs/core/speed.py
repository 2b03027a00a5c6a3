"""The twist every law sends, shaped alike: its speed (controller.speed), the budget
(controller.max_twist and controller.max_acceleration) and the guard of assumption 1.

A law proposes a twist [omega; v] (frame C) [rad/s; m/s]. The core multiplies it by one
factor, which keeps its direction (and for a law without memory its path: only the time
along it changes), the least of:

- the guard: the largest factor that keeps every point in view, at the end of this
  tick, within q / w times `bound` [px] of each place it had q ticks before since the
  exposure of the frame the law acted on, w the latency and one tick (the window of
  assumption 1). A window of w ticks then moves a point no more than the bound, and the
  pace is even: a point moves at most bound / w a tick, however fast the law asks (a
  greedy guard, allowing each tick what the window has left, would alternate between
  fast ticks and standing still). From its place q ticks before, the point has already
  moved a_q (the camera's motion since, as the view brought it forward); this tick's
  twist, times s, moves it s b more (to first order: b is the period times its pixel
  velocity, through K_hat at its estimated depth). So |a_q + s b| <= q bound / w, a
  quadratic in s (largest_factor). A point that has already moved more than that from a
  place may only be brought back toward it;
- the budget: |omega| <= max_twist[0], |v| <= max_twist[1];
- with speed `paper`, 1: the law's own twist, slowed only where the guard or the budget
  ask. With speed `fastest`, no more than FASTEST_STEP of the image error left in one
  tick (no point moves, on average, more than that fraction of its distance to its
  desired place), so that near the goal the decay is fast but never overshoots.

The acceleration bound then blends the twist from the last one told (motion.rate_limited),
and the guard checks the result on the exact motion of the tick (prediction.move_points at
the same depths) and scales it once more where the first-order model or the blend left it
beyond the bound: assumption 1 is kept even against the acceleration bound.
"""

import math

import numba
import numpy as np

from drake_vs.core import CACHE_KERNELS
from drake_vs.core.motion import rate_limited
from drake_vs.core.prediction import camera_motion, move_points, norm3

# What set the factor of a tick's twist (logged per tick as the command's `limit`).
LAW, GUARD, BUDGET, STEP = 0, 1, 2, 3
LIMITS = ("law", "guard", "budget", "step")
# speed fastest: the largest fraction of the image error left that one tick may cover.
# With the frame brought forward to now, the loop's error then shrinks by this much a
# tick (to 1e-3 of itself in 31 ticks, 1.6 s at 50 ms), and a pose estimate off by
# tens of percent still never overshoots.
FASTEST_STEP = 0.2
GUARD_SIGMAS = 3.0  # standard deviations of the assumed pixel noise the guard leaves to the noise
# What the guard leaves to its model of this tick's motion [px], which moves each point
# at its estimated depth: what a few refinements on the exact motion leave.
GUARD_MODEL_PX = 0.1
GUARD_REFINEMENTS = 4  # first-order corrections of the guard's factor on the exact motion, at most


def guard_bound(tick_bound: float, pixel_noise: float) -> float:
    """The motion [px] the guard allows a point over its window: the bound assumption 1
    rests on (the outer band, or a CBF law's margin) less what the noise and the model
    take of it (never below 0)."""
    return max(tick_bound - GUARD_SIGMAS * pixel_noise - GUARD_MODEL_PX, 0.0)


@numba.njit(cache=CACHE_KERNELS)
def largest_factor(a: np.ndarray, b: np.ndarray, bound: float) -> float:
    """The largest s >= 0 with |a_i + s b_i| <= max(bound, |a_i|) for every row i of a and
    b (k, 2) [px]: each point's motion so far a_i and its motion b_i under the unscaled
    twist. A point already beyond the bound may move back toward where it started, no
    further than it is. Infinite when no point moves."""
    factor = np.inf
    for i in range(a.shape[0]):
        bb = b[i, 0] * b[i, 0] + b[i, 1] * b[i, 1]
        if bb == 0.0:
            continue
        ab = a[i, 0] * b[i, 0] + a[i, 1] * b[i, 1]
        aa = a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1]
        limit = max(bound * bound, aa)
        # aa + 2 s ab + s^2 bb <= limit holds between the roots; aa <= limit puts 0 between them.
        s = (-ab + math.sqrt(max(ab * ab - bb * (aa - limit), 0.0))) / bb
        factor = min(factor, max(s, 0.0))
    return factor


@numba.njit(cache=CACHE_KERNELS)
def tick_motion(pixels: np.ndarray, depths: np.ndarray, fallback_depths: np.ndarray, twist, period, K_hat, K_hat_inv):
    """b (n, 2) [px]: each point's first-order image motion over one period [s] under the
    twist [omega; v] (frame C), from its pixel now and its depth [m] (fallback_depths where
    it is not known: nan or not positive), through K_hat."""
    n = pixels.shape[0]
    b = np.empty((n, 2))
    w0, w1, w2, v0, v1, v2 = twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]
    for i in range(n):
        u, v = pixels[i, 0], pixels[i, 1]
        x = K_hat_inv[0, 0] * u + K_hat_inv[0, 1] * v + K_hat_inv[0, 2]
        y = K_hat_inv[1, 1] * v + K_hat_inv[1, 2]
        Z = depths[i] if depths[i] > 0.0 and depths[i] < np.inf else fallback_depths[i]
        dx = x * y * w0 - (1.0 + x * x) * w1 + y * w2 + (x * v2 - v0) / Z
        dy = (1.0 + y * y) * w0 - x * y * w1 - x * w2 + (y * v2 - v1) / Z
        b[i, 0] = period * (K_hat[0, 0] * dx + K_hat[0, 1] * dy)
        b[i, 1] = period * K_hat[1, 1] * dy
    return b


@numba.njit(cache=CACHE_KERNELS)
def guard_factor(moved: np.ndarray, b: np.ndarray, bound: float, window: int) -> float:
    """largest_factor over every place: moved (m, k, 2) [px], each point's motion to now
    from each of its m places since the exposure (the oldest first, one a tick), and b
    (k, 2) [px], its motion this tick; the place q ticks before the tick's end within q /
    window times the bound [px]."""
    factor = np.inf
    m = moved.shape[0]
    for j in range(m):
        factor = min(factor, largest_factor(moved[j], b, bound * (m - j) / window))
    return factor


@numba.njit(cache=CACHE_KERNELS)
def exact_guard(twist, moved, pixels, depths, fallback_depths, bound, window, period, K_hat, K_hat_inv) -> float:
    """The factor <= 1 that keeps the points moved (m, k, 2) [px] so far within the bound
    [px] (guard_factor) under the exact motion of the twist [omega; v] (frame C) held for a
    period [s] (prediction.move_points, at the depths [m], fallback_depths where not
    known): the first-order factor of the exact motion, a few times over."""
    known = (depths > 0.0) & (depths < np.inf)
    at = np.where(known, depths, fallback_depths)
    factor = 1.0
    for _ in range(GUARD_REFINEMENTS):
        X = camera_motion((factor * twist).reshape(1, 6), period)
        b = move_points(pixels, at, X, K_hat, K_hat_inv)[0] - pixels
        further = guard_factor(moved, b, bound, window)
        if further >= 1.0:
            break
        factor *= further
    return factor


@numba.njit(cache=CACHE_KERNELS)
def budget_factor(twist: np.ndarray, max_twist: np.ndarray) -> float:
    """The largest factor that keeps |omega| and |v| within max_twist [rad/s, m/s]
    (infinite entries: no bound); infinite for a zero twist."""
    factor = np.inf
    for part, bound in ((0, max_twist[0]), (3, max_twist[1])):
        size = norm3(twist[part : part + 3])
        if size > 0.0 and bound < np.inf:
            factor = min(factor, bound / size)
    return factor


@numba.njit(cache=CACHE_KERNELS)
def step_factor(b: np.ndarray, error: np.ndarray) -> float:
    """speed fastest's bound: the factor at which the points' mean motion in a tick, b
    (k, 2) [px] unscaled, is FASTEST_STEP of their mean distance to the desired view,
    error (k, 2) [px]; infinite when nothing moves."""
    moved = 0.0
    left = 0.0
    for i in range(b.shape[0]):
        moved += math.sqrt(b[i, 0] * b[i, 0] + b[i, 1] * b[i, 1])
        left += math.sqrt(error[i, 0] * error[i, 0] + error[i, 1] * error[i, 1])
    return FASTEST_STEP * left / moved if moved > 0.0 else np.inf


@numba.njit(cache=CACHE_KERNELS)
def speed_factor(twist, moved, pixels, depths, kept, consistent, fastest, constants):
    """(factor, limit): what the module's first part multiplies the law's twist [omega; v]
    (frame C) [rad/s; m/s] by, and what set it (LAW, GUARD, BUDGET, STEP); shaped
    describes the arguments."""
    K_hat, K_hat_inv, desired, depths_desired, period, bound, window, max_twist, _ = constants
    if not twist.any():
        return 1.0, LAW
    b = tick_motion(pixels, depths, depths_desired, twist, period, K_hat, K_hat_inv)
    factor, limit = 1.0, LAW
    if fastest and consistent.any():
        factor, limit = step_factor(b[consistent], pixels[consistent] - desired[consistent]), STEP
        if factor == np.inf:  # nothing moves: the law's own twist
            factor, limit = 1.0, LAW
    budget = budget_factor(twist, max_twist)
    if budget < factor:
        factor, limit = budget, BUDGET
    guard = guard_factor(moved[:, kept], b[kept], bound, window) if bound < np.inf else np.inf
    if guard < factor:
        factor, limit = guard, GUARD
    return factor, limit


@numba.njit(cache=CACHE_KERNELS)
def shaped(twist, told, moved, pixels, depths, kept, consistent, fastest, constants):
    """(twist, factor, limit): the law's twist [omega; v] (frame C) [rad/s; m/s] times the
    factor the module describes, blended from the last twist told at the acceleration
    bound, and what set the factor (LAW, GUARD, BUDGET, STEP).

    moved (m, n, 2) [px]: each point's motion to now from each of its m places since the
    exposure of the frame acted on (that exposure's, then each tick's);
    pixels (n, 2) [px] and depths (n,) [m]: each point now; kept (n,): the points the guard
    keeps in view; consistent (n,): those the image error counts; fastest: speed fastest.
    constants: (K_hat, K_hat_inv, desired pixels (n, 2) [px] through K_hat, the desired
    depths (n,) [m] for a depth not known, period [s], guard bound [px] (inf: no guard),
    the guard's window [ticks] (the latency and one), max_twist [rad/s, m/s],
    max_acceleration [rad/s^2, m/s^2] (inf: no bound))."""
    K_hat, K_hat_inv, _, depths_desired, period, bound, window, _, max_acceleration = constants
    twist = np.ascontiguousarray(twist)
    factor, limit = speed_factor(twist, moved, pixels, depths, kept, consistent, fastest, constants)
    blended = rate_limited(factor * twist, told, max_acceleration[0], max_acceleration[1], period)
    if bound < np.inf and kept.any() and blended.any():
        at = pixels[kept], depths[kept], depths_desired[kept]
        again = exact_guard(blended, moved[:, kept], *at, bound, window, period, K_hat, K_hat_inv)
        if again < 1.0:
            blended, factor, limit = again * blended, again * factor, GUARD
    return blended, factor, limit
