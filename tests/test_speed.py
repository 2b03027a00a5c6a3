"""The twist every law sends, shaped alike (core.speed): the guard of assumption 1 against
its closed form, the budget, speed fastest, and what they keep on whole runs."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS

from drake_vs.core import speed
from drake_vs.core.laws import LAWS
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario, servo_spec

# The two starts (in the goal frame) that lost a point under the whole camera chain before
# the guard: 160 and 180 deg, on Example 2's points.
LOST_BEFORE = (
    ([0.746, -2.606, -0.639], [0.669, -0.423, 1.806]),
    ([-2.085, -2.075, 1.101], [0.439, 0.659, 1.706]),
)


def _scenario(name="example2.yaml", **controller):
    s = load_scenario(DIAGRAMS / name)
    s.controller = dataclasses.replace(s.controller, **controller)
    return s


def test_the_largest_factor_is_the_closed_form_of_each_point():
    # A point 3 px along from where it was seen, moving 1 px a tick further: 2 ticks' worth
    # of twist reach the 5 px bound; across its motion so far, sqrt(5^2 - 3^2) = 4.
    assert speed.largest_factor(np.array([[3.0, 0.0]]), np.array([[1.0, 0.0]]), 5.0) == pytest.approx(2.0)
    assert speed.largest_factor(np.array([[3.0, 0.0]]), np.array([[0.0, 1.0]]), 5.0) == pytest.approx(4.0)
    # Already beyond the bound: only back toward where it was seen, as far as it is now.
    assert speed.largest_factor(np.array([[6.0, 0.0]]), np.array([[1.0, 0.0]]), 5.0) == 0.0
    assert speed.largest_factor(np.array([[6.0, 0.0]]), np.array([[-1.0, 0.0]]), 5.0) == pytest.approx(12.0)
    # The least over the points; a point that does not move bounds nothing.
    a, b = np.array([[3.0, 0.0], [0.0, 0.0], [1.0, 1.0]]), np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert speed.largest_factor(a, b, 5.0) == pytest.approx(2.0)
    assert speed.largest_factor(a[1:], b[1:], 5.0) == np.inf


def test_with_latency_the_guard_keeps_every_window_and_an_even_pace():
    """A point moved 1 px a tick over the 2 ticks of latency (places 2, 1 and 0 px back),
    the window 3 ticks: each place q ticks back bounds it at q / 3 of the bound, so that
    this tick's motion is at most bound / 3 (the pace) and the window's at most the bound."""
    bound = 4.8
    moved = np.array([[[2.0, 0.0]], [[1.0, 0.0]], [[0.0, 0.0]]])  # from the exposure's place to now's
    b = np.array([[1.0, 0.0]])
    factor = speed.guard_factor(moved, b, bound, 3)
    assert factor == pytest.approx(bound / 3)
    assert 2.0 + factor <= bound  # the whole window
    # Without latency (one place, now's), the bound in one tick.
    assert speed.guard_factor(moved[-1:], b, bound, 1) == pytest.approx(bound)


def test_the_guard_bound_leaves_the_noise_its_share():
    assert speed.guard_bound(5.0, 0.0) == pytest.approx(5.0 - speed.GUARD_MODEL_PX)
    assert speed.guard_bound(5.0, 0.25) == pytest.approx(5.0 - 3 * 0.25 - speed.GUARD_MODEL_PX)
    assert speed.guard_bound(0.5, 1.0) == 0.0


def test_the_budget_scales_the_whole_twist_and_keeps_its_direction():
    twist = np.array([0.3, -0.4, 0.0, 0.05, 0.0, -0.2])  # |omega| 0.5, |v| 0.206
    factor = speed.budget_factor(twist, np.array([0.2, 0.1]))
    assert factor == pytest.approx(min(0.2 / 0.5, 0.1 / np.linalg.norm(twist[3:])))
    assert speed.budget_factor(twist, np.array([np.inf, np.inf])) == np.inf
    # shaped on a view with nothing to guard: the budget's factor, the direction kept
    n = 1
    constants = (np.eye(3), np.eye(3), np.zeros((n, 2)), np.ones(n), 0.05, np.inf, 1, np.array([0.2, 0.1]))
    constants += (np.array([np.inf, np.inf]),)
    pixels, none = np.zeros((n, 2)), np.zeros(n, bool)
    shaped, scale, limit = speed.shaped(
        twist, np.zeros(6), np.zeros((1, n, 2)), pixels, np.ones(n), none, none, False, constants
    )
    assert limit == speed.BUDGET and scale == pytest.approx(factor)
    np.testing.assert_allclose(shaped, factor * twist)
    assert np.linalg.norm(shaped[:3]) <= 0.2 + 1e-12 and np.linalg.norm(shaped[3:]) <= 0.1 + 1e-12


@pytest.mark.parametrize("law", [name for name in LAWS if name != "vpc"] + ["vpc"])
def test_no_law_s_twist_exceeds_the_budget(law):
    s = _scenario(law=law, max_twist=[0.05, 0.02])
    s.simulation.duration = 4.0
    tr = simulate(s)
    assert np.linalg.norm(tr.omega, axis=1).max() <= 0.05 + 1e-9
    assert np.linalg.norm(tr.v, axis=1).max() <= 0.02 + 1e-9


def test_the_paper_s_gains_are_slowed_only_where_the_guard_asks():
    """Example 2 without latency: the guard never acts (its largest shift, 4.15 px, is
    within the bound); with 0.15 s of latency it paces every window of 4 ticks within the
    outer band, which the summary measures on the true image."""
    s = _scenario()
    s.simulation.duration = 20.0
    summary = summarize(simulate(s), s)
    assert summary["guard_ticks"] == 0 and summary["speed_limits"]["law"] == 400
    s.camera.latency = 0.15
    summary = summarize(simulate(s), s)
    assert summary["guard_ticks"] > 0 and summary["least_guard_factor"] < 1.0
    assert summary["assumption_1_held"] and summary["max_latency_shift_px"] <= s.controller.outer_band
    assert summary["fov_kept"]


@pytest.mark.parametrize("chain_seed", [0, 1, 2])
@pytest.mark.parametrize("start", LOST_BEFORE, ids=["160deg", "180deg"])
def test_every_point_is_kept_under_the_whole_chain_from_the_starts_that_lost_one(start, chain_seed):
    """0.1 s of latency, 10 % of the frames lost, 2 % wrong matches and 0.25 px of noise:
    every window of the latency and a tick moves every point less than the outer band on
    the true image, and no point leaves it."""
    s = _scenario("example2_noise.yaml")
    s.camera = dataclasses.replace(s.camera, latency=0.1, frame_drop=0.1, outliers=0.02)
    s.initial_camera.rotation, s.initial_camera.position = start
    s.simulation.seed = chain_seed
    s.simulation.duration = 120.0
    summary = summarize(simulate(s), s)
    assert summary["fov_kept"], summary["min_margin_px"]
    assert summary["max_latency_shift_px"] <= s.controller.outer_band
    assert summary["guard_ticks"] > 0


def test_fastest_keeps_every_window_within_the_band_and_converges_sooner():
    """Example 2 at speed fastest: every tick's largest shift within the outer band on the
    true image, the budget held, and converged in a fraction of the paper's time."""
    paper = _scenario(max_twist=[0.2, 0.1])
    fastest = _scenario(max_twist=[0.2, 0.1], speed="fastest")
    summaries = [summarize(simulate(s), s) for s in (paper, fastest)]
    for summary in summaries:
        assert summary["converged"] and summary["fov_kept"]
        assert summary["max_tick_shift_px"] <= 5.0
        assert summary["peak_rotation_speed"] <= 0.2 + 1e-9 and summary["peak_translation_speed"] <= 0.1 + 1e-9
    assert summaries[1]["time_to_converge"] < 0.5 * summaries[0]["time_to_converge"]
    assert summaries[1]["speed_limits"]["budget"] > 0 and summaries[1]["speed_limits"]["step"] > 0


@pytest.mark.parametrize("start", LOST_BEFORE, ids=["160", "180"])
def test_fastest_keeps_every_window_within_the_band_from_hard_starts(start):
    s = _scenario(speed="fastest", max_twist=[0.3, 0.15])
    s.initial_camera.rotation, s.initial_camera.position = start
    s.simulation.duration = 300.0
    summary = summarize(simulate(s), s)
    assert summary["converged"] and summary["fov_kept"]
    assert summary["assumption_1_held"] and summary["max_tick_shift_px"] <= s.controller.outer_band


def test_speed_fastest_needs_a_budget():
    from drake_vs.scenario.checks import ScenarioError, check_scenario

    with pytest.raises(ScenarioError, match="give controller.max_twist"):
        check_scenario(_scenario(speed="fastest"))


def test_the_spec_holds_the_guard_s_pace_and_its_bound():
    s = _scenario()
    s.camera.latency = 0.1
    spec = servo_spec(s)
    assert spec.tick_bound == ("the outer band", 5.0)
    assert spec.pace == pytest.approx(speed.guard_bound(5.0, 0.0) / 3)
    s.controller.guard = False
    assert servo_spec(s).pace == np.inf
