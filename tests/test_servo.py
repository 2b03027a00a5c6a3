"""The servo core's decisions: dwell and hysteresis, occluded and escaping points, the
stop threshold, and the memory the systems carry between ticks."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS, K_PAPER

from drake_vs.core.estimation import EssentialFit, EstimateStatus, RelativePose
from drake_vs.core.laws.switching import Memory
from drake_vs.core.rotation import rotation_exp
from drake_vs.core.servo import (
    CONSISTENT,
    INCONSISTENT,
    NOT_SEEN,
    Command,
    Estimate,
    ServoCore,
    control,
    noise_image_error,
)
from drake_vs.core.switching import Mode
from drake_vs.scenario import load_scenario, servo_spec
from drake_vs.scenario.quantities import intrinsics_estimate

K_INV = np.linalg.inv(K_PAPER)
INTERIOR = np.array([[100, 60], [220, 60], [160, 100], [100, 140], [220, 140], [130, 90], [190, 110]], float)


@pytest.fixture
def spec():
    return servo_spec(load_scenario(DIAGRAMS / "example2.yaml"))


def _estimate(pixels, visible, r=(0.0, -0.5, 0.0), t_dir=(-1.0, 0.0, 0.0), error=0.2, status=EstimateStatus.OK):
    """An estimate of the frame at time 0 with the points at `pixels`, seen where visible."""
    pose = RelativePose(status, np.asarray(r, float), np.asarray(t_dir, float), parallax=1.0)
    seen = np.where(np.asarray(visible, bool), CONSISTENT, NOT_SEEN)
    return Estimate(pose, error, None, np.asarray(pixels, float), seen).as_vector()


def _decide(spec, memory, estimate):
    """(mode, twist, next memory) of one control decision at time 0 on that estimate."""
    command, memory = control(spec, memory, estimate, Command.initial(spec.n, spec.history, spec.period), 0.0)
    np.testing.assert_array_equal(
        command[Command.ESTIMATE : Command.ESTIMATE + Estimate.size(spec.n)], estimate
    )  # carried
    return *Command.split(command), memory


def _tick(spec, memory, extra_pixel, visible=None, **estimate):
    pixels = np.vstack((INTERIOR, extra_pixel))
    visible = np.ones(8, bool) if visible is None else np.asarray(visible)
    return _decide(spec, memory, _estimate(pixels, visible, **estimate))


def _run(spec, memory, extra_pixels, **estimate):
    """The modes of consecutive ticks with the eighth point at each of extra_pixels."""
    modes = []
    for pixel in extra_pixels:
        mode, _, memory = _tick(spec, memory, pixel, **estimate)
        modes.append(mode)
    return modes, memory


def test_the_dwell_holds_a_state_before_a_switch_that_relaxes_it(spec):
    # The point enters A1 (S2R, at once), then goes back deep into A0: S1 only after the dwell.
    ticks = spec.params.dwell_ticks
    modes, _ = _run(spec, Memory.initial(8), [[7, 100]] + [[40, 100]] * (ticks + 2))
    assert modes[0] == Mode.S2R
    assert modes[1:ticks] == [Mode.S2R] * (ticks - 1)
    assert modes[ticks + 1] == Mode.S1


def test_the_dwell_never_delays_s3(spec):
    # Just after entering S2R, the point reaches A2: S3 at the same tick.
    modes, _ = _run(spec, Memory.initial(8), [[7, 100], [4, 100]])
    assert modes == [Mode.S2R, Mode.S3]
    # and S3 is left only after the dwell, and once the point is past the hysteresis
    ticks = spec.params.dwell_ticks
    modes, _ = _run(spec, Memory.initial(8), [[4, 100]] + [[5.0 + 0.5 * spec.params.hysteresis, 100]] * (ticks + 3))
    assert set(modes) == {Mode.S3}


def test_a_point_that_vanishes_inside_a0_is_occluded_and_left_out(spec):
    memory = _tick(spec, Memory.initial(8), [160, 50])[2]
    visible = [True] * 7 + [False]
    mode, twist, memory = _tick(spec, memory, [160, 50], visible=visible, status=EstimateStatus.TOO_FEW_POINTS)
    assert mode == Mode.HOLD  # 7 left: too few for the estimate, and nothing to bring back
    np.testing.assert_array_equal(twist, np.zeros(6))


def test_a_point_that_vanishes_from_the_bands_is_escaping_and_the_servo_backs_off(spec):
    memory = _tick(spec, Memory.initial(8), [7, 100])[2]
    visible = [True] * 7 + [False]
    mode, twist, memory = _tick(spec, memory, [7, 100], visible=visible, status=EstimateStatus.TOO_FEW_POINTS)
    assert mode == Mode.S3  # backing off needs no pose estimate
    assert twist[5] < 0 and np.all(twist[:5] == 0)


def test_a_retreat_for_a_missing_point_is_bounded(spec):
    memory = _tick(spec, Memory.initial(8), [7, 100])[2]
    visible = [True] * 7 + [False]
    modes = []
    for _ in range(spec.params.retreat_ticks + 3):
        mode, _, memory = _tick(spec, memory, [7, 100], visible=visible, status=EstimateStatus.TOO_FEW_POINTS)
        modes.append(mode)
    ticks = spec.params.retreat_ticks
    assert modes[:ticks] == [Mode.S3] * ticks
    assert modes[-1] == Mode.HOLD  # given up: too few points left, reported as a hold
    assert Memory.from_vector(memory).given_up[7]
    # When it comes back it counts again.
    memory = _tick(spec, memory, [40, 100])[2]
    assert not Memory.from_vector(memory).given_up[7]


def test_with_more_than_eight_points_an_occluded_one_does_not_stop_the_servo(spec):
    spec = dataclasses.replace(spec, m_desired=np.vstack((spec.m_desired, spec.m_desired[:2])))
    pixels = np.vstack((INTERIOR, [[160, 50], [150, 120], [170, 80]]))
    spec = dataclasses.replace(spec, depths_desired=np.append(spec.depths_desired, spec.depths_desired[:2]))
    memory = _decide(spec, Memory.initial(10), _estimate(pixels, np.ones(10, bool)))[2]
    visible = np.array([True] * 9 + [False])
    mode, twist, _ = _decide(spec, memory, _estimate(pixels, visible))
    assert mode == Mode.S1
    assert np.linalg.norm(twist) > 0


def test_the_baselines_ignore_missing_points(spec):
    for law in ("pbvs", "ibvs"):
        law_spec = dataclasses.replace(spec, law=law)
        memory = _tick(law_spec, Memory.initial(8), [7, 100])[2]
        mode, *_ = _tick(law_spec, memory, [7, 100], visible=[True] * 7 + [False])
        assert mode == Mode.S1


def test_converged_keeps_regulating_at_the_goal(spec):
    below = 0.5 * spec.stop_threshold
    mode, twist, _ = _tick(spec, Memory.initial(8), [160, 50], r=[0.0, 1e-4, 0.0], error=below)
    assert mode == Mode.CONVERGED
    np.testing.assert_allclose(twist[:3], [0.0, spec.gains.rotation * 1e-4, 0.0])


def test_the_terminal_phase_runs_ibvs_inside_a0_only(spec):
    spec = dataclasses.replace(spec, params=dataclasses.replace(spec.params, terminal_error=0.05))
    mode, *_ = _tick(spec, Memory.initial(8), [160, 50], error=0.04)
    assert mode == Mode.TERMINAL
    mode, *_ = _tick(spec, Memory.initial(8), [160, 50], error=0.06)
    assert mode == Mode.S1
    mode, *_ = _tick(spec, Memory.initial(8), [7, 100], r=[0.0, 0.05, 0.0], error=0.04)
    assert mode == Mode.S1  # a point in A1: not the terminal phase (S1 by the small rotation)


def test_the_noise_floor_of_the_image_error_matches_a_monte_carlo():
    rng = np.random.default_rng(0)
    noise = rng.normal(scale=0.7, size=(200_000, 2))
    sampled = np.linalg.norm(noise @ K_INV[:2, :2].T, axis=1)
    assert noise_image_error(np.linalg.inv(K_PAPER), 0.7) == pytest.approx(sampled.mean(), rel=0.01)
    assert noise_image_error(np.linalg.inv(K_PAPER), 0.7, squared=True) == pytest.approx((sampled**2).mean(), rel=0.01)


def test_the_stop_threshold_is_raised_above_what_the_assumed_noise_gives():
    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    assert servo_spec(scenario).stop_threshold == scenario.controller.stop_error
    scenario.camera.pixel_noise = 1.0
    assert servo_spec(scenario).stop_threshold == pytest.approx(
        2 * noise_image_error(np.linalg.inv(intrinsics_estimate(scenario)), 1.0)
    )
    scenario.controller.pixel_noise = 0.0  # the controller may assume otherwise
    assert servo_spec(scenario).stop_threshold == scenario.controller.stop_error


def test_the_memory_survives_its_vector():
    memory = Memory(Mode.S2T, 7, np.array([3.0, np.inf, 12.5]), np.array([2, 0, 1]), np.array([True, False, False]), 30)
    back = Memory.from_vector(memory.as_vector())
    assert back.state == memory.state and back.held == memory.held and back.retreat == memory.retreat
    np.testing.assert_array_equal(back.last_margin, memory.last_margin)
    np.testing.assert_array_equal(back.zones, memory.zones)
    np.testing.assert_array_equal(back.given_up, memory.given_up)


def test_the_estimate_survives_its_vector():
    fit = EssentialFit(rotation_exp(np.array([0.1, -0.2, 0.3])), np.array([0.0, 0.6, 0.8]), 0.25)
    pose = RelativePose(EstimateStatus.OK, np.array([0.1, -0.2, 0.3]), fit.t_dir, 0.04, 0.3, fit)
    pixels, seen, depths = np.array([[10.0, 20.0], [30.0, 40.0]]), np.array([CONSISTENT, INCONSISTENT]), np.ones(2)
    estimate = Estimate(pose, 0.07, fit, pixels, seen, depths, exposure=0.4, fresh=False, stamp=0.35, t=np.ones(3))
    back = Estimate.from_vector(estimate.as_vector())
    assert back.pose.status == EstimateStatus.OK and back.image_error == 0.07
    assert (back.pose.parallax, back.pose.residual_px) == (0.04, 0.3)
    np.testing.assert_array_equal(back.pose.r, pose.r)
    np.testing.assert_array_equal(back.warm_start.R_CW, fit.R_CW)
    np.testing.assert_array_equal(back.warm_start.t_dir, fit.t_dir)
    assert back.warm_start.cost == 0.25
    np.testing.assert_array_equal(back.pixels, pixels)
    np.testing.assert_array_equal(back.seen, seen)
    np.testing.assert_array_equal(back.depths, depths)
    np.testing.assert_array_equal(back.t, np.ones(3))
    assert (back.exposure, back.fresh, back.stamp) == (0.4, False, 0.35)
    assert Estimate.from_vector(Estimate(pose, 0.07, None, pixels, seen).as_vector()).warm_start is None


def test_the_command_holds_the_twist_the_mode_the_estimate_the_time_and_the_twists_before(spec):
    estimate = _estimate(np.vstack((INTERIOR, [[160, 50]])), np.ones(8, bool))
    first, _ = control(spec, Memory.initial(8), estimate, Command.initial(8, spec.history, spec.period), 0.0)
    command, _ = control(spec, Memory.initial(8), estimate, first, spec.period)
    assert len(command) == Command.size(8, spec.history)
    mode, twist = Command.split(command)
    assert mode == Mode.S1 and np.linalg.norm(twist) > 0
    assert command[Command.logged(8)] == spec.period  # its time
    np.testing.assert_array_equal(command[Command.logged(8) + 1 : Command.logged(8) + 7], Command.split(first)[1])
    logged = np.vstack((command, Command.initial(8, spec.history, spec.period)))[:, : Command.logged(8)]
    rows = Command.unpack(logged)
    np.testing.assert_array_equal(rows["state"], [Mode.S1, Mode.S1])
    np.testing.assert_array_equal(np.hstack((rows["omega"][0], rows["v"][0])), twist)
    np.testing.assert_array_equal(rows["r_estimate"][0], [0.0, -0.5, 0.0])
    assert rows["image_error"][0] == 0.2 and rows["estimate_status"][0] == EstimateStatus.OK
    np.testing.assert_array_equal(np.hstack((rows["omega"][1], rows["v"][1])), np.zeros(6))  # before the first tick
    np.testing.assert_array_equal(rows["point_status"][0], np.full(8, CONSISTENT))


def test_the_core_is_deterministic(spec):
    rng = np.random.default_rng(3)
    pixels = [np.vstack((INTERIOR, [[160, 50]])) + rng.normal(scale=0.3, size=(8, 2)) for _ in range(30)]

    def run():
        core = ServoCore(spec)
        return np.array([core.step(p, np.ones(8, bool))[1] for p in pixels])

    np.testing.assert_array_equal(run(), run())


def test_s2t_turns_as_much_as_keeps_the_points_in_the_bands_moving_inward(spec):
    """S2T (rotation pushing the point at the left side out, translation bringing it in)
    blends in the largest part of the rotation that takes back at most half of the
    translation's inward motion there: the rotation never falls to zero while some of it
    can go on."""
    from drake_vs.core.laws.switching import BLEND_SHARE

    mode, twist, _ = _tick(spec, Memory.initial(8), [7, 100], r=[0.0, 0.5, 0.0], t_dir=[-1.0, 0.0, 0.0])
    assert mode == Mode.S2T
    full = spec.gains.rotation * 0.5
    assert 0.0 < twist[1] < full and twist[3] < 0.0
    # The point's pixel velocity: at most half of the translation's inward motion taken back.
    x, y = spec.K_hat_inv[:2] @ np.array([7.0, 100.0, 1.0])
    depth = spec.depths_desired[7]
    inward_v = -twist[3] / depth  # x' = -v_x / Z
    outward_w = (1 + x * x) * twist[1]  # x' = -(1 + x^2) omega_y
    assert outward_w == pytest.approx(BLEND_SHARE * inward_v, rel=1e-6)


def test_a_relaxed_state_is_taken_only_if_it_keeps_the_points_out_of_the_bands_for_the_dwell(spec):
    """S2R, then the point deep in A0 after the dwell: S1 if S1 keeps it there for the
    dwell, else S2R stays (the rotation alone is what brought it in)."""
    ticks = spec.params.dwell_ticks
    # r along -y turns every point right: S1's translation to the left (t_dir +x: v_x > 0
    # moves points left) brings the eighth point back to the left band within the dwell.
    toward = dict(r=[0.0, -0.5, 0.0], t_dir=[1.0, 0.0, 0.0], error=2.0)
    modes, _ = _run(spec, Memory.initial(8), [[7, 100]] + [[16, 100]] * (ticks + 2), **toward)
    assert modes[0] == Mode.S2R and set(modes[1:]) == {Mode.S2R}
    away = dict(r=[0.0, -0.5, 0.0], t_dir=[-1.0, 0.0, 0.0], error=2.0)
    modes, _ = _run(spec, Memory.initial(8), [[7, 100]] + [[16, 100]] * (ticks + 2), **away)
    assert modes[ticks + 1] == Mode.S1


def test_a_wrong_match_let_through_near_the_border_counts_where_the_point_was_predicted(spec):
    """The point at the left border (2 px, in A2), measured 7 px further in (a wrong match
    within the prediction's gate, taken as consistent): Table I counts it where the frame
    before put it, and backs off (S3) as it would for the true point."""
    pixels = np.vstack((INTERIOR, [[9.0, 100.0]]))
    predicted = np.vstack((INTERIOR, [[2.0, 100.0]]))
    pose = RelativePose(EstimateStatus.OK, np.array([0.0, 0.5, 0.0]), np.array([-1.0, 0.0, 0.0]), parallax=1.0)
    estimate = Estimate(pose, 0.2, None, pixels, np.full(8, CONSISTENT), predicted=predicted).as_vector()
    mode, _, _ = _decide(spec, Memory.initial(8), estimate)
    assert mode == Mode.S3
    # Seen where it was predicted (within the noise), the point is where it was seen.
    near = np.vstack((INTERIOR, [[9.5, 100.0]]))
    estimate = Estimate(pose, 0.2, None, pixels, np.full(8, CONSISTENT), predicted=near).as_vector()
    assert _decide(spec, Memory.initial(8), estimate)[0] == Mode.S2T
