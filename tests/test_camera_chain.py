"""A real camera's chain: the latency, lost frames and wrong matches in the simulator, and
a controller that brings frames forward, carries on without them and tells wrong
matches from the points."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS, K_PAPER
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from test_adversarial import SIMULATE, assert_one_line, run

from drake_vs.core.camera import STAMP, frame_stamp, normalize, project, split_measurement, stamped
from drake_vs.core.chain import corrupt
from drake_vs.core.estimation import EstimateStatus, RelativePose, estimate_relative_pose
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.prediction import camera_motion, depths_from_pose, move_points
from drake_vs.core.rotation import rotation_angles, rotation_exp
from drake_vs.core.servo import (
    CONSISTENT,
    INCONSISTENT,
    Command,
    Estimate,
    ServoCore,
    control,
    estimate,
    initial_memory,
)
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario, servo_spec
from drake_vs.scenario.quantities import desired_view, initial_pose, target_points, true_intrinsics
from drake_vs.scenario.schema import AUTO_TERMINAL_ERROR
from drake_vs.systems.camera_chain import add_camera_chain

EXAMPLE2 = (DIAGRAMS / "example2.yaml").read_text()


@pytest.fixture
def example2():
    return load_scenario(DIAGRAMS / "example2.yaml")


class Recorder(LeafSystem):
    """Reads its input at a periodic update, as the controller reads the measurement."""

    def __init__(self, size: int, period: float):
        super().__init__()
        self._input = self.DeclareVectorInputPort("measurement", size)
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._read)
        self.read = []

    def _read(self, context, _state):
        self.read.append((context.get_time(), self._input.Eval(context).copy()))


class Clock(LeafSystem):
    """Detections (3n) whose pixels all read the time [s], every point seen."""

    def __init__(self, n: int):
        super().__init__()
        self._n = n
        self.DeclareVectorOutputPort("detections", 3 * n, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(np.concatenate((np.full(2 * self._n, context.get_time()), np.ones(self._n))))


@pytest.mark.parametrize("latency_ticks", [0, 1, 3])
def test_a_frame_reaches_the_controller_exactly_the_latency_after_its_exposure(example2, latency_ticks):
    """Read as the controller's update reads it, the measurement at tick k is the frame
    exposed `latency` earlier, stamped with that time; the ticks before the first arrives
    bring no frame, and no frame arrives twice. (A drop rate of 1e-12 keeps the chain a
    system at zero latency too.)"""
    period = example2.controller.period
    example2.camera.latency = latency_ticks * period
    example2.camera.frame_drop = 1e-12
    builder = DiagramBuilder()
    clock = builder.AddSystem(Clock(8))  # detections that say when they were exposed
    measurement, _ = add_camera_chain(builder, clock.get_output_port(), example2, period)
    recorder = builder.AddSystem(Recorder(3 * 8 + STAMP, period))
    builder.Connect(measurement, recorder.get_input_port())
    Simulator(builder.Build()).AdvanceTo(8 * period)
    exposures = []
    for k, (t, value) in enumerate(recorder.read):
        assert t == pytest.approx(k * period)
        exposure, arrived = frame_stamp(value)
        assert arrived == (k >= latency_ticks)
        if arrived:
            assert exposure == pytest.approx(t - example2.camera.latency)
            assert value[0] == pytest.approx(exposure)  # the detections of that exposure
            exposures.append(exposure)
    assert len(set(exposures)) == len(exposures) == len(recorder.read) - latency_ticks


def test_a_perfect_chain_is_the_detections_themselves(example2):
    """No latency, no loss, no wrong match: no chain system and no faults port; the
    estimator stamps each frame with its tick, and the run logs no fault."""
    builder = DiagramBuilder()
    clock = builder.AddSystem(Clock(8))
    measurement, faults = add_camera_chain(builder, clock.get_output_port(), example2, example2.controller.period)
    assert measurement is clock.get_output_port() and faults is None
    example2.simulation.duration = 1.0
    run = simulate(example2)
    assert not run.frame_dropped.any() and not run.wrong_matches.any()
    np.testing.assert_allclose(run.frame_exposure, run.time)  # each tick's own frame
    assert run.frame_fresh.all()


def test_frames_are_lost_and_points_wrongly_matched_at_their_rates():
    rng = np.random.default_rng(7)
    n, frames = 8, 20_000
    detections = np.concatenate((np.full(2 * n, 50.0), np.ones(n)))
    lost, wrong = 0, 0
    for k in range(frames):
        frame, dropped, wrong_k = corrupt(detections, 0.05 * k, rng, 320.0, 200.0, 0.05, 0.2)
        lost += dropped
        wrong += wrong_k.sum()
        exposure, arrived = frame_stamp(frame)
        assert exposure == 0.05 * k and arrived == (not dropped)
        pixels, seen = split_measurement(frame)
        if dropped:  # a lost frame is no frame: nothing in it to take for one
            assert not seen.any() and not wrong_k.any()
        else:
            assert seen.all()
            np.testing.assert_array_equal(pixels[~wrong_k], 50.0)
            assert np.all((pixels[wrong_k] >= 0) & (pixels[wrong_k] <= (320.0, 200.0)))
    # binomial: 4 standard deviations
    assert abs(lost / frames - 0.2) < 4 * np.sqrt(0.2 * 0.8 / frames)
    kept = frames - lost
    assert abs(wrong / (kept * n) - 0.05) < 4 * np.sqrt(0.05 * 0.95 / (kept * n))


def test_the_chain_is_seeded_and_its_faults_are_logged(example2):
    example2.camera.frame_drop, example2.camera.outliers = 0.3, 0.1
    example2.simulation.duration = 5.0
    a, b = simulate(example2), simulate(example2)
    np.testing.assert_array_equal(a.frame_dropped, b.frame_dropped)
    np.testing.assert_array_equal(a.wrong_matches, b.wrong_matches)
    assert 0.15 < a.frame_dropped.mean() < 0.45 and 0.05 < a.wrong_matches.mean() < 0.15
    # A lost frame leaves the tick without a new frame: the estimate is carried, not renewed
    # (as it is for a frame with too many wrong matches to act on).
    assert not a.frame_fresh[1:][a.frame_dropped[1:]].any()
    example2.simulation.seed = 1
    assert not np.array_equal(simulate(example2).frame_dropped, a.frame_dropped)


# The prediction


def test_points_brought_forward_land_where_the_camera_sees_them_later(example2):
    """A point seen at its depth and moved by the twists held since is where the camera
    sees it then: exactly, as the rotation; and at the depths the desired view and the
    rotation give (depths_from_pose), to rounding."""
    p_WP, K = target_points(example2), true_intrinsics(example2)
    X_WC = initial_pose(example2)
    twists = np.array(
        [[0.1, -0.2, 0.05, 0.02, -0.01, 0.03], [0.05, 0.1, -0.1, -0.02, 0.0, 0.01], [0.0, 0.3, 0, 0, 0, 0]]
    )
    later = X_WC
    for twist in twists:
        later = integrate_body_twist(later, twist, 0.05)
    pixels, depths = project(p_WP, X_WC, K)
    expected, expected_depths = project(p_WP, later, K)
    X = camera_motion(twists, 0.05)
    moved, moved_depths = move_points(pixels, depths, X, K, np.linalg.inv(K))
    np.testing.assert_allclose(moved, expected, atol=1e-9)
    np.testing.assert_allclose(moved_depths, expected_depths, rtol=1e-9)
    # the depths, from the desired view and the true rotation alone
    m, m_desired = normalize(pixels, np.linalg.inv(K)), normalize(desired_view(example2), np.linalg.inv(K))
    R_CW = X_WC.rotation().inverse().matrix()
    t, estimated = depths_from_pose(m, m_desired, p_WP[:, 2].copy(), R_CW)
    np.testing.assert_allclose(estimated, depths, rtol=1e-9)
    np.testing.assert_allclose(t, X_WC.inverse().translation(), atol=1e-9)
    # at a wrong depth, only the translation's part is wrong
    rotated = move_points(pixels, np.full(8, np.inf), X, K, np.linalg.inv(K))[0]
    rotation_only = camera_motion(twists * [1, 1, 1, 0, 0, 0], 0.05)
    np.testing.assert_allclose(rotated, move_points(pixels, depths, rotation_only, K, np.linalg.inv(K))[0], atol=1e-9)


# The estimate


def _views(n=12, seed=3, angle=0.4):
    """n points and a camera pose seeing them all: (p_WP, X_WC, pixels, desired)."""
    rng = np.random.default_rng(seed)
    p_WP = rng.uniform([-0.3, -0.2, 0.7], [0.3, 0.2, 1.1], (n, 3))
    X_WC = RigidTransform(RotationMatrix(rotation_exp(np.array([0.1, angle, -0.1]))), [0.15, -0.05, -0.1])
    pixels, depths = project(p_WP, X_WC, K_PAPER)
    assert np.all(depths > 0)
    return p_WP, X_WC, pixels, project(p_WP, RigidTransform(), K_PAPER)[0]


def _spec_for(example2, p_WP, noise=0.25):
    example2.target.points = p_WP.tolist()
    example2.camera.pixel_noise = noise
    return servo_spec(example2)


def test_a_wrong_match_does_not_move_the_estimate_as_it_moves_least_squares(example2):
    """One of 12 points a wrong match, at 0.25 px of noise: the least-squares fit is pulled
    off; the estimate from scratch (leave one out) names the wrong point, as OpenCV's
    RANSAC (findEssentialMat) does, and is the fit of the others."""
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(11)
    p_WP, X_WC, pixels, desired = _views()
    spec = _spec_for(example2, p_WP)
    measured = pixels + rng.normal(scale=0.25, size=pixels.shape)
    measured[5] = [40.0, 170.0]  # a wrong match
    R_true = X_WC.rotation().inverse().matrix()
    K_inv = np.linalg.inv(K_PAPER)
    least_squares = estimate_relative_pose(normalize(measured, K_inv), normalize(desired, K_inv), K_PAPER, 0.25)
    ls_error = rotation_angles(rotation_exp(least_squares.r).T @ R_true)
    initial = Command.initial(spec.n, spec.history, spec.period)
    est = Estimate.from_vector(estimate(spec, stamped(np.concatenate((measured.ravel(), np.ones(12))), 0.0), initial))
    robust_error = rotation_angles(rotation_exp(est.pose.r).T @ R_true)
    E, inliers = cv2.findEssentialMat(desired, measured, K_PAPER, method=cv2.RANSAC, prob=0.999, threshold=1.0)
    _, R_cv, _, _ = cv2.recoverPose(E, desired, measured, K_PAPER, mask=inliers)
    cv_error = rotation_angles(R_cv.T @ R_true)
    assert est.seen[5] == INCONSISTENT and np.all(est.seen[np.arange(12) != 5] == CONSISTENT)
    assert not inliers.ravel()[5]  # the reference finds the same wrong match
    # the estimate is the fit of the other eleven; the noise leaves both it and the
    # reference a few hundredths of a radian off here, the wrong match pulls least squares off
    without = np.arange(12) != 5
    clean = estimate_relative_pose(
        normalize(measured[without], K_inv), normalize(desired[without], K_inv), K_PAPER, 0.25
    )
    np.testing.assert_allclose(est.pose.r, clean.r, atol=1e-6)
    assert ls_error > 4 * max(robust_error, cv_error)


def test_a_point_far_from_its_prediction_is_flagged_and_the_fit_stays(example2):
    """Tracking: the last frame's points moved by the twist held since predict this
    frame's; a point seen 60 px from its prediction is a wrong match, left out of the fit,
    and its pixel is the prediction."""
    p_WP, X_WC, pixels, desired = _views(n=8)
    spec = _spec_for(example2, p_WP, noise=0.0)
    core = ServoCore(spec)
    _, twist, first = core.step(pixels, np.ones(8, bool))
    assert np.all(first.seen == CONSISTENT)
    later = integrate_body_twist(X_WC, twist, spec.period)
    truth = project(p_WP, later, K_PAPER)[0]
    wrong = truth.copy()
    wrong[2] += [60.0, -30.0]
    _, _, est = core.step(wrong, np.ones(8, bool))
    assert est.seen[2] == INCONSISTENT and np.all(est.seen[np.arange(8) != 2] == CONSISTENT)
    np.testing.assert_allclose(est.pixels[2], truth[2], atol=0.05)  # where its last view moves to
    R_true = later.rotation().inverse().matrix()
    assert rotation_angles(rotation_exp(est.pose.r).T @ R_true) < 1e-6


def _servo_near_the_goal(wrong_from, wrong_to, seed, point=3):
    """Example 2's servo at 0.25 px, stepped on a free-flying camera from 10 cm and 13
    degrees off the goal, where 8 points leave the pose weakly determined, with `point` a
    wrong match (at least 30 px from its true pixel and from the last wrong one) at the
    ticks in [wrong_from, wrong_to): (true rotation error of each estimate [rad], the
    point's status at each tick), over 80 ticks. Point 3 is the one whose absence
    the fit of the others feels most here (11 degrees against 2.6 with it, seed 0)."""
    scenario = load_scenario(DIAGRAMS / "example2_noise.yaml")
    spec, p_WP, K = servo_spec(scenario), target_points(scenario), true_intrinsics(scenario)
    X_WC = RigidTransform(RotationMatrix(rotation_exp(np.array([0.1, 0.2, -0.05]))), [0.1, -0.1, 0.05])
    rng = np.random.default_rng(seed)
    core, errors, status, wrong = ServoCore(spec), [], [], np.zeros(2)
    for k in range(80):
        truth = project(p_WP, X_WC, K)[0]
        pixels = truth + rng.normal(scale=0.25, size=truth.shape)
        draw = rng.uniform([0.0, 0.0], [320.0, 200.0], (20, 2))
        far = (np.linalg.norm(draw - truth[point], axis=1) > 30) & (np.linalg.norm(draw - wrong, axis=1) > 30)
        if wrong_from <= k < wrong_to:
            pixels[point] = wrong = draw[far][0]
        _, twist, est = core.step(pixels, np.ones(8, bool))
        errors.append(rotation_angles(rotation_exp(est.pose.r).T @ X_WC.rotation().inverse().matrix()))
        status.append(est.seen[point])
        X_WC = integrate_body_twist(X_WC, twist, spec.period)
    return np.array(errors), np.array(status)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_point_left_out_enters_the_fit_where_predicted_and_comes_back(seed):
    """Point 3 a wrong match for 2 s: it is flagged at every one of those frames, and
    enters the fit where its last view moves to, so the estimate stays as good as on the
    same noise without the wrong match (left out of the fit, the other 7 points let the
    noise move it 5.6 to 11.5 degrees here, against 2.6 to 5 degrees without the wrong
    match); at the first right frame after, it is consistent again."""
    clean, _ = _servo_near_the_goal(0, 0, seed)
    errors, status = _servo_near_the_goal(20, 60, seed)
    assert np.all(status[20:60] == INCONSISTENT) and np.all(status[60:] == CONSISTENT)
    assert errors[20:60].max() < clean[20:60].max() + np.radians(1.0)


def test_a_flagged_point_seen_twice_where_its_measurement_moves_is_taken_again(example2):
    """A point seen 20 px from its prediction is flagged; seen at the next frame where
    that measurement moves to, it is the point (the prediction had drifted): consistent
    again. Seen elsewhere again, it stays flagged."""
    p_WP, X_WC, pixels, desired = _views(n=8)
    spec = _spec_for(example2, p_WP, noise=0.0)

    def status_at_third_frame(offset_then):
        core, pose = ServoCore(spec), X_WC
        offsets = [np.zeros(2), np.array([20.0, 0.0]), offset_then]
        for offset in offsets:
            seen = project(p_WP, pose, K_PAPER)[0]
            seen[2] += offset
            _, twist, est = core.step(seen, np.ones(8, bool))
            pose = integrate_body_twist(pose, twist, spec.period)
            if offset is offsets[1]:
                assert est.seen[2] == INCONSISTENT
        return est.seen[2]

    assert status_at_third_frame(np.array([20.0, 0.0])) == CONSISTENT
    assert status_at_third_frame(np.array([-40.0, 30.0])) == INCONSISTENT


def test_a_flagged_points_prediction_drives_table_i_not_its_measurement(example2):
    """A wrong match at the image's centre while the point is predicted in A2 (2 px from
    the border): S3, as the prediction asks; the same point seen there as a consistent
    one gives S3 too, while the wrong reading alone would have given S1."""
    spec = servo_spec(example2)
    interior = np.array([[100, 60], [220, 60], [160, 100], [100, 140], [220, 140], [130, 90], [190, 110]], float)
    pose = RelativePose(EstimateStatus.OK, np.array([0.0, 0.05, 0.0]), np.array([-1.0, 0.0, 0.0]), parallax=0.1)
    initial = Command.initial(8, spec.history, spec.period)

    def mode_of(pixel_of_point_7, seen_7):
        pixels = np.vstack((interior, [pixel_of_point_7]))
        seen = np.array([CONSISTENT] * 7 + [seen_7])
        command, _ = control(
            spec, initial_memory(spec), Estimate(pose, 0.2, None, pixels, seen).as_vector(), initial, 0.0
        )
        return Command.split(command)[0]

    assert mode_of([2.0, 100.0], INCONSISTENT) == Mode.S3  # its estimate pixel is the prediction
    assert mode_of([160.0, 120.0], CONSISTENT) == Mode.S1


def test_without_frames_the_servo_goes_on_from_its_prediction_then_holds(example2):
    spec = servo_spec(example2)
    core = ServoCore(spec)
    pixels, _ = project(target_points(example2), initial_pose(example2), true_intrinsics(example2))
    mode, twist, _ = core.step(pixels, np.ones(8, bool))
    modes, twists = [], []
    for _ in range(spec.frame_timeout + 3):
        mode, twist, est = core.step(pixels, np.ones(8, bool), arrived=False)
        modes.append(mode)
        twists.append(twist)
        assert not est.fresh
    assert Mode.HOLD not in modes[: spec.frame_timeout]  # the frame timeout: 10 ticks by default
    assert all(np.linalg.norm(t) > 0 for t in twists[: spec.frame_timeout])
    assert modes[spec.frame_timeout :] == [Mode.HOLD] * 3
    np.testing.assert_array_equal(twists[-1], np.zeros(6))
    mode, twist, est = core.step(pixels, np.ones(8, bool))  # a frame again
    assert est.fresh and mode != Mode.HOLD


# Closed loops


def test_example2_at_150_ms_keeps_every_point_and_converges(example2):
    """Brought forward over the latency and paced by the guard, Example 2 keeps every
    point, holds assumption 1 over every window of 4 ticks, and switches no more than the
    bound that no chattering asks of it without latency (tests/test_paper_claims.py)."""
    example2.camera.latency = 0.15
    summary = summarize(simulate(example2), example2)
    assert summary["fov_kept"] and summary["converged"] and summary["assumption_1_held"]
    assert summary["switches"] <= 60
    # uncompensated, a point is lost: the controller assumes no latency
    example2.controller.latency = 0.0
    assert not summarize(simulate(example2), example2)["fov_kept"]


def test_example2_with_5_percent_wrong_matches_settles_within_2_mm():
    scenario = load_scenario(DIAGRAMS / "example2_noise.yaml")  # 0.25 px, 300 s, the terminal phase
    scenario.camera.outliers = 0.05
    trajectory = simulate(scenario)
    summary = summarize(trajectory, scenario)
    assert summary["fov_kept"] and summary["converged"]
    last = trajectory.time >= trajectory.time[-1] - 20.0
    assert np.linalg.norm(trajectory.camera_position[last], axis=1).max() < 2e-3
    assert max(rotation_angles(R) for R in trajectory.camera_rotation[last]) < np.radians(0.2)
    assert summary["wrong_matches_flagged"] > 0.9 * summary["wrong_matches"]


def test_terminal_error_auto_is_on_for_a_noisy_camera_only(example2):
    assert servo_spec(example2).params.terminal_error == 0.0  # exact data: the paper's examples stay the paper's
    noisy = dataclasses.replace(example2, camera=dataclasses.replace(example2.camera, pixel_noise=0.25))
    assert servo_spec(noisy).params.terminal_error == AUTO_TERMINAL_ERROR
    rendered = load_scenario(DIAGRAMS / "example2_rendered.yaml")
    rendered.controller.terminal_error = "auto"
    assert servo_spec(rendered).params.terminal_error == AUTO_TERMINAL_ERROR  # the detector's 0.15 px
    explicit = dataclasses.replace(noisy, controller=dataclasses.replace(noisy.controller, terminal_error=0.0))
    assert servo_spec(explicit).params.terminal_error == 0.0


def test_the_summary_counts_the_latency_in_assumption_1(example2):
    """Over 0.15 s of latency a command acts 4 ticks after its image: the summary measures
    every point's motion over windows of 4 ticks, which the guard keeps within the band."""
    example2.camera.latency = 0.15
    example2.simulation.duration = 5.0
    summary = summarize(simulate(example2), example2)
    assert summary["max_latency_shift_px"] > 3.5 * summary["max_tick_shift_px"]
    assert summary["max_latency_shift_px"] <= example2.controller.outer_band


# Bad values


@pytest.mark.parametrize(
    "change, expected",
    [
        ("camera:\n  latency: -0.05", "camera.latency must be non-negative"),
        ("camera:\n  latency: 0.07", "multiple of controller.period"),
        ("camera:\n  latency: 2.0", "at most 20"),
        ("camera:\n  frame_drop: 1.0", "camera.frame_drop is a probability"),
        ("camera:\n  outliers: -0.1", "camera.outliers is a probability"),
        ("controller:\n  latency: 0.03", "controller.latency (0.03 s) must be a multiple"),
        ("controller:\n  frame_timeout: 10.0", "frame_timeout"),
        ("controller:\n  terminal_error: soon", "terminal_error must be a number or auto"),
    ],
)
def test_bad_chain_values_are_one_line(tmp_path, change, expected):
    section, line = change.split("\n")
    text = EXAMPLE2.replace(f"{section}\n", f"{section}\n{line}\n", 1)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert_one_line(run(SIMULATE, path, "--out", tmp_path / "out"), expected)
    assert not (tmp_path / "out").exists()


def test_a_controller_latency_without_a_camera_one_is_allowed(tmp_path):
    """The controller may assume a latency the simulated camera does not have (a real
    cell's, say): it then brings each frame forward that long, and runs."""
    path = tmp_path / "assumed.yaml"
    path.write_text(EXAMPLE2.replace("controller:\n", "controller:\n  latency: 0.1\n", 1))
    result = run(SIMULATE, path, "--duration", 2, "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
