"""The CBF laws' safety filter (core.barrier): a safe nominal twist passes unchanged, an
unsafe one is changed just enough (against the closed form of one constraint), an
infeasible filter falls back to backward motion, the rows hold over the whole depth
interval, and the laws keep every point in view in closed loop, measured on the true
projections."""

import dataclasses
import signal

import numpy as np
import pytest
from conftest import DIAGRAMS, K_PAPER, stopped_run
from test_adversarial import SIMULATE, assert_one_line, run

from drake_vs.core.barrier import Barrier, SafetyFilter, barrier_rows, depth_interval, shortfall
from drake_vs.core.camera import interaction_matrix, normalize, stamped
from drake_vs.core.estimation import EstimateStatus, RelativePose
from drake_vs.core.laws import LAWS
from drake_vs.core.servo import CONSISTENT, Command, Estimate, control, initial_memory
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario, servo_spec
from drake_vs.scenario.quantities import cbf_config

K_INV = np.linalg.inv(K_PAPER)
WIDTH, HEIGHT = 320.0, 200.0
INTERIOR = np.array([[100, 60], [220, 60], [160, 100], [100, 140], [220, 140], [130, 90]], float)


def _measurement(pixels):
    """A frame of pixels (all visible) exposed and arrived at time 0."""
    return stamped(np.concatenate((np.ravel(pixels), np.ones(len(pixels)))).astype(float), 0.0)


def _cbf_spec(**cbf):
    scenario = load_scenario(DIAGRAMS / "example2_cbf.yaml")
    scenario.controller.cbf = dataclasses.replace(cbf_config(scenario), **cbf)
    return servo_spec(scenario)


def _control(spec, pixels):
    """One control decision on the pixels (all seen, consistent), of a pose estimate of a
    rotation and a translation that both move the points left (the pixels come from no
    pose: the filter's input is the law's twist), at an image error of 0.2."""
    pose = RelativePose(EstimateStatus.OK, np.array([0.0, 0.5, 0.0]), np.array([1.0, 0.0, 0.0]), parallax=1.0)
    est = Estimate(pose, 0.2, None, np.asarray(pixels, float), np.full(len(pixels), CONSISTENT)).as_vector()
    initial = Command.initial(spec.n, spec.history, spec.period)
    command, memory = control(spec, initial_memory(spec), est, initial, 0.0)
    return (*Command.split(command), memory), est


def _true_barrier_rates(pixels, twist, depth, margin, alpha):
    """dh/dt + alpha h [px/s] of every point and side (left, right, top, bottom) at one
    depth [m], from the interaction matrix of core.camera (not from the filter's rows)."""
    m = normalize(pixels, K_INV)
    pixel_velocity = (interaction_matrix(m, np.full(len(m), depth)) @ twist).reshape(-1, 2) @ K_PAPER[:2, :2].T
    u, v = pixels.T
    h = np.stack((u, WIDTH - u, v, HEIGHT - v), axis=1) - margin
    dh = np.stack((pixel_velocity[:, 0], -pixel_velocity[:, 0], pixel_velocity[:, 1], -pixel_velocity[:, 1]), axis=1)
    return dh + alpha * h


def test_the_depth_interval_is_the_desired_depths_widened_by_the_ratio():
    assert depth_interval(np.array([0.65, 0.8, 0.92]), 3.0) == pytest.approx((0.65 / 3, 0.92 * 3))
    spec = _cbf_spec(depth_ratio=2.0)
    assert (spec.barrier.depth_min, spec.barrier.depth_max) == pytest.approx((0.65 / 2, 0.92 * 2))


@pytest.mark.parametrize("law", ["cbf", "cbf_ibvs"])
def test_a_safe_nominal_twist_passes_unchanged(law):
    # Every point well inside: the filtered law commands exactly its baseline's twist.
    spec = dataclasses.replace(_cbf_spec(), law=law)
    baseline = dataclasses.replace(spec, law=LAWS[law].filters, barrier=None)
    pixels = np.vstack((INTERIOR, [[200, 80], [120, 120]]))
    (mode, twist, _), _ = _control(spec, pixels)
    (nominal_mode, nominal, _), _ = _control(baseline, pixels)
    A, lower = barrier_rows(_measurement(pixels), spec.K_hat, spec.K_hat_inv, WIDTH, HEIGHT, spec.barrier)
    assert shortfall(A, lower, nominal) == 0  # safe by every row
    assert mode == nominal_mode == Mode.S1
    assert np.linalg.norm(nominal) > 0 and np.array_equal(twist, nominal)


@pytest.mark.parametrize(
    "side, pixel, nominal",
    [
        ("left", [20.0, 100.0], [0.0, 0.5, 0.0, 0.02, 0.0, 0.0]),  # omega_y > 0 moves points left
        ("right", [300.0, 100.0], [0.0, -0.5, 0.0, -0.02, 0.0, 0.0]),
        ("top", [160.0, 15.0], [-0.5, 0.0, 0.0, 0.0, 0.02, 0.0]),  # omega_x < 0 moves points up
        ("bottom", [160.0, 185.0], [0.5, 0.0, 0.0, 0.0, -0.02, 0.0]),
    ],
)
def test_an_unsafe_twist_is_changed_just_enough_against_the_closed_form(side, pixel, nominal):
    # One point 15 px from a side, one depth (ratio 1), a twist that moves it towards that
    # side; a second point, hidden, deep in the margin. Only that side's row is active,
    # and the QP's answer is the projection onto it.
    depth, margin, alpha = 0.8, 5.0, 1.0
    barrier = Barrier(margin, alpha, depth, depth, depth)
    measurement = np.array([*pixel, 1.0, 1.0, 1.0, 0.0])  # (u, v) of both points, then visibility
    nominal = np.array(nominal)
    A, lower = barrier_rows(measurement, K_PAPER, K_INV, WIDTH, HEIGHT, barrier)
    assert np.all(A[8:] == 0) and np.all(lower[8:] == -np.inf)  # the hidden point has no say
    twist = SafetyFilter(len(lower), depth).solve(nominal, A, lower)
    # The closed form, from the interaction matrix: a . xi >= b for a = dh/dxi, b = -alpha h.
    point = np.array([pixel])
    axis, sign = {"left": (0, 1), "right": (0, -1), "top": (1, 1), "bottom": (1, -1)}[side]
    a = sign * K_PAPER[axis, :2] @ interaction_matrix(normalize(point, K_INV), np.array([depth]))
    h = {"left": pixel[0], "right": WIDTH - pixel[0], "top": pixel[1], "bottom": HEIGHT - pixel[1]}[side] - margin
    b = -alpha * h
    W_inv = np.diag([1.0, 1.0, 1.0] + [depth**2] * 3)
    assert a @ nominal < b  # the nominal twist breaks the barrier
    expected = nominal + W_inv @ a * (b - a @ nominal) / (a @ W_inv @ a)
    np.testing.assert_allclose(twist, expected, rtol=1e-6, atol=1e-9)
    assert a @ twist == pytest.approx(b, abs=1e-6)  # just enough: on the barrier, not beyond
    assert _true_barrier_rates(point, twist, depth, margin, alpha).min() >= -1e-6


def test_an_unsafe_twist_through_the_law_is_filtered_and_meets_every_row():
    spec = _cbf_spec()
    barrier = spec.barrier
    pixels = np.vstack((INTERIOR, [[160, 50], [9, 100]]))  # the last one 4 px beyond the margin
    (mode, twist, _), _ = _control(spec, pixels)
    A, lower = barrier_rows(_measurement(pixels), spec.K_hat, spec.K_hat_inv, WIDTH, HEIGHT, barrier)
    (_, nominal, _), _ = _control(dataclasses.replace(spec, law="pbvs", barrier=None), pixels)
    assert shortfall(A, lower, nominal) > 0
    assert mode == Mode.FILTERED and shortfall(A, lower, twist) <= 1e-6
    assert not np.allclose(twist, nominal)
    for depth in (barrier.depth_min, barrier.depth_max):  # independently of the rows
        assert _true_barrier_rates(pixels, twist, depth, barrier.margin, barrier.alpha).min() >= -1e-6


def test_the_rows_hold_for_every_depth_in_the_interval_and_not_beyond():
    # A point near the left side and a nominal sideways translation that moves it left:
    # the filtered twist keeps dh/dt >= -alpha h at every depth of the interval.
    spec = _cbf_spec(depth_ratio=2.0)
    barrier = spec.barrier
    pixels = np.vstack((INTERIOR, [[160, 50], [12, 100]]))
    nominal = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 0.0])
    A, lower = barrier_rows(_measurement(pixels), spec.K_hat, spec.K_hat_inv, WIDTH, HEIGHT, barrier)
    twist = SafetyFilter(len(lower), barrier.depth_scale).solve(nominal, A, lower)
    for depth in np.linspace(barrier.depth_min, barrier.depth_max, 41):
        rates = _true_barrier_rates(pixels, twist, depth, barrier.margin, barrier.alpha)
        assert rates.min() >= -1e-6, depth
    # Nearer than the interval, the translation moves the point faster than the rows allow.
    assert _true_barrier_rates(pixels, twist, barrier.depth_min / 2, barrier.margin, barrier.alpha).min() < -1.0


def test_contradictory_rows_have_no_solution():
    a = np.array([[1.0, 0, 0, 0, 0, 0], [-1.0, 0, 0, 0, 0, 0]])
    assert SafetyFilter(2, 0.8).solve(np.zeros(6), a, np.array([1.0, 1.0])) is None


def test_an_infeasible_filter_falls_back_to_backward_motion():
    # Two points on the principal row, 4 px beyond the margin at the left and right sides,
    # and depths anywhere in [0.065, 9.2] m (ratio 10): no twist moves both inward at every
    # depth (the common rotation and the sideways translation cancel in their difference,
    # which only the approach can change, and it moves the nearest depths ~140x faster).
    spec = _cbf_spec(depth_ratio=10.0)
    pixels = np.vstack((INTERIOR, [[1, 100], [319, 100]]))
    (mode, twist, _), est = _control(spec, pixels)
    assert mode == Mode.FALLBACK
    error = est[9]
    np.testing.assert_array_equal(twist, [0, 0, 0, 0, 0, -spec.gains.backward * error])


@pytest.mark.parametrize("law", ["cbf", "cbf_ibvs"])
def test_the_cbf_laws_keep_every_point_in_view_on_example_2(law):
    scenario = load_scenario(DIAGRAMS / "example2_cbf.yaml")
    scenario.controller.law = law
    summary = summarize(simulate(scenario), scenario)
    assert summary["fov_kept"]
    assert summary["ticks"]["FILTERED"] > 0 and summary["ticks"]["FALLBACK"] == 0
    # The true projections stay near the margin: beyond it by less than a pixel at worst.
    assert summary["min_margin_px"] >= cbf_config(scenario).margin - 1.0
    if law == "cbf":
        assert summary["converged"] and summary["final_position_error"] < 1e-3
    else:  # IBVS backs the camera away from the target first (3 m), and is still closing in at 150 s
        assert summary["settled_image_error_px"] < 3.0 and summary["max_distance_to_target"] > 2.0


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("alpha: 10 ", "alpha: 21 ", "controller.cbf.alpha must be in (0, 1/period]"),
        ("alpha: 10 ", "alpha: 0 ", "controller.cbf.alpha must be in"),
        ("margin: 5 ", "margin: -1 ", "controller.cbf.margin must be positive"),
        ("margin: 5 ", "margin: 60 ", "the desired view is not controller.cbf.margin inside"),
        ("depth_ratio: 3 ", "depth_ratio: 0.5 ", "controller.cbf.depth_ratio must be in [1, 100]"),
        ("depth_ratio: 3 ", "depth_ratio: 1000000 ", "controller.cbf.depth_ratio must be in [1, 100]"),
        ("depth_ratio: 3 ", "depth_ratio: .nan ", "controller.cbf.depth_ratio is not a finite number"),
        ("alpha: 10 ", "alpha: 10\n    gamma: 2 ", "controller.cbf.gamma"),
    ],
    ids=[
        "alpha beyond 1/period",
        "alpha zero",
        "negative margin",
        "margin beyond the goal",
        "ratio < 1",
        "huge ratio",
        "nan",
        "typo",
    ],
)
def test_bad_cbf_settings_are_one_line(tmp_path, old, new, expected):
    text = (DIAGRAMS / "example2_cbf.yaml").read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    assert_one_line(run(SIMULATE, path, "--out", tmp_path / "out"), expected)
    assert not (tmp_path / "out").exists()


COMPARE = SIMULATE.parent / "compare_laws.py"


def test_the_compare_command_draws_every_law_from_the_same_start(tmp_path):
    out = tmp_path / "laws.png"
    result = run(COMPARE, "example2_cbf", "--laws", "switching", "cbf", "--duration", "3", "--out", out)
    assert result.returncode == 0, result.stderr
    assert [line.split(":")[0] for line in result.stdout.splitlines()[:2]] == ["law switching", "law cbf"]
    assert out.read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize(
    "args, expected",
    [
        (("--out", "{tmp}/laws.txt"), "--out must be a PNG file"),
        (("--out", "{tmp}/missing/laws.png"), "--out must be a PNG file in an existing folder"),
        (("--laws", "cbf", "cbf", "--out", "{tmp}/laws.png"), "--laws lists a law twice"),
        (("--laws", "lqr", "--out", "{tmp}/laws.png"), "controller.law must be one of"),
        (("arm_example2", "--out", "{tmp}/laws.png"), "the scenario has a robot"),
        (("{tmp}/none.yaml", "--out", "{tmp}/laws.png"), "none.yaml"),
    ],
    ids=["not png", "no folder", "law twice", "unknown law", "robot", "missing scenario"],
)
def test_bad_compare_arguments_are_one_line_and_write_nothing(tmp_path, args, expected):
    result = run(COMPARE, *(a.format(tmp=tmp_path) for a in args))
    assert_one_line(result, expected)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "signum, status, what", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_a_stopped_comparison_is_one_line_and_writes_nothing(tmp_path, signum, status, what):
    out = tmp_path / "laws.png"
    returned, stderr = stopped_run(COMPARE, "--duration", 5000, "--out", out, signum=signum, after=5.0)
    assert returned == status, stderr
    assert stderr.strip().splitlines() == [f"drake-vs-compare: {what}; no results written"]
    assert list(tmp_path.iterdir()) == []
