"""The arm as real arms are: a start with room, a carrier that says when it cannot follow,
slowing near a singularity, smooth commands and a hand-eye error."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS, carrier_with_constant_twist
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import DoDifferentialInverseKinematics

from drake_vs.carriers.arm import (
    MIN_START_MANIPULABILITY,
    arm_carrier,
    ik_solutions,
    initial_joints,
    make_arm_plant,
    start_room,
)
from drake_vs.carriers.arm_systems import (
    SLOW_MANIPULABILITY,
    STOP_MANIPULABILITY,
    camera_jacobian,
    camera_twist,
    diff_ik_parameters,
    follows,
    manipulability,
    measured_motion,
    reach,
    world_twist,
    wrapped_near,
)
from drake_vs.core.motion import body_twist, integrate_body_twist, rate_limited
from drake_vs.diagram import simulate
from drake_vs.results.summary import format_summary, summarize
from drake_vs.results.trajectory import STOP_REASONS, CarrierStatus
from drake_vs.scenario import load_scenario
from drake_vs.scenario.quantities import hand_eye_transform, initial_pose
from drake_vs.scenario.schema import HandEyeErrorConfig
from drake_vs.sweep import Trial, load_sweep, trial_scenario

UR = DIAGRAMS / "ur_example2.yaml"
TURN = 2.0 * np.pi


def _seconds(scenario, duration):
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, duration=duration))


def _room(plant, robot, q) -> float:
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return manipulability(camera_jacobian(plant, context, robot.camera), reach(plant, robot.camera))


# The start


def test_the_start_takes_the_mid_range_turn_of_a_two_turn_joint():
    scenario = load_scenario(UR)
    plant, _, robot = make_arm_plant(scenario)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    two_turns = upper - lower > TURN  # every joint but the elbow (+-pi)
    assert two_turns.sum() == 5
    # An IK solution turned a whole turn toward a limit, on each such joint that allows it:
    # the same pose, which wrapped_near brings back to within half a turn of the middle.
    q = ik_solutions(plant, robot, initial_pose(scenario), scenario.simulation.seed)[0]
    far = wrapped_near(plant, q) + np.where(two_turns, np.where(q < 0, TURN, -TURN), 0.0)
    far = np.where((far >= lower) & (far <= upper), far, q)
    assert np.any(np.abs(far[two_turns]) > np.pi)
    np.testing.assert_allclose(wrapped_near(plant, far), wrapped_near(plant, q), atol=1e-12)
    assert np.all(np.abs(wrapped_near(plant, far)[two_turns]) <= np.pi + 1e-12)
    # initial_joints starts the arm there: every two-turn joint within half a turn of 0,
    # the camera at initial_camera.
    q0, _ = initial_joints(scenario, plant, robot)
    assert np.all(np.abs(q0[two_turns]) <= np.pi)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    X_error = initial_pose(scenario).InvertAndCompose(robot.camera.CalcPoseInWorld(context))
    assert np.linalg.norm(X_error.translation()) < 1e-6


def test_the_start_keeps_away_from_a_singular_configuration():
    """Of two starts, the one nearer the middle of the ranges is singular (wrist 2 at 0,
    wrist 1 and 3 aligned): the start takes the other."""
    scenario = load_scenario(UR)
    plant, _, robot = make_arm_plant(scenario)
    regular, _ = initial_joints(scenario, plant, robot)
    singular = np.zeros(6)
    singular[[1, 2, 3]] = [-1.0, 1.0, 0.5]
    assert _room(plant, robot, singular) < 1e-9 < MIN_START_MANIPULABILITY <= _room(plant, robot, regular)
    middle = np.zeros(6)
    assert np.sum(singular**2) < np.sum((regular - middle) ** 2)  # the singular one is nearer the middle
    poses = np.zeros((1, 3, 4))  # only the start is looked at
    np.testing.assert_array_equal(start_room(plant, robot, [singular, regular], poses)[0], regular)
    # Without another, the singular one is all there is.
    np.testing.assert_array_equal(start_room(plant, robot, [singular], poses)[0], singular)


def test_the_summary_reports_the_starts_room():
    scenario = _seconds(load_scenario(UR), 2.0)
    summary = summarize(simulate(scenario), scenario)
    plant, _, robot = make_arm_plant(scenario)
    q0, along = initial_joints(scenario, plant, robot)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    assert summary["start_limit_distance"] == pytest.approx(np.minimum(q0 - lower, upper - q0).min(), abs=1e-6)
    assert summary["start_manipulability"] == pytest.approx(_room(plant, robot, q0), rel=1e-6)
    assert summary["min_manipulability"] <= summary["start_manipulability"]
    assert summary["robot_status"] == "ok" and summary["stop_reason"] is None
    assert summary["path_room"] == along >= 1.0  # the way to the goal keeps the floors


# Following


def test_manipulability_is_the_smallest_singular_value_and_zero_at_the_wrist_singularity():
    """Against numpy's SVD of the Jacobian with its translation rows over the reach, on
    random configurations of the UR-like arm, and 0 (to rounding) with wrist 2 at 0,
    where wrist 1 and wrist 3 align."""
    plant, _, robot = make_arm_plant(load_scenario(UR))
    context, scale = plant.CreateDefaultContext(), reach(plant, robot.camera)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (20, 6)):
        plant.SetPositions(context, q)
        J = camera_jacobian(plant, context, robot.camera)
        expected = np.linalg.svd(np.vstack((J[:3], J[3:] / scale)), compute_uv=False)[-1]
        assert manipulability(J, scale) == pytest.approx(expected, rel=1e-9, abs=1e-12)
        q[4] = 0.0
        plant.SetPositions(context, q)
        assert manipulability(camera_jacobian(plant, context, robot.camera), scale) < 1e-7


def test_differential_ik_from_the_jacobian_plans_what_it_plans_from_the_plant():
    """The carrier hands Drake's differential IK the Jacobian it computed for the
    manipulability: the joint velocities are those of the overload that takes the plant,
    limits and null-space centring (arm7, redundant) included."""
    for name in ("arm7_example2.yaml", "ur_example2.yaml"):
        scenario = load_scenario(DIAGRAMS / name)
        plant, _, robot = make_arm_plant(scenario)
        q0, _ = initial_joints(scenario, plant, robot)
        params = diff_ik_parameters(plant, scenario.controller.period, q0)
        context = plant.CreateDefaultContext()
        rng = np.random.default_rng(4)
        for q in q0 + rng.uniform(-0.3, 0.3, (5, len(q0))):
            plant.SetPositions(context, q)
            V_WC = rng.uniform(-0.2, 0.2, 6)
            J = camera_jacobian(plant, context, robot.camera)
            from_plant = DoDifferentialInverseKinematics(plant, context, V_WC, robot.camera, params)
            from_J = DoDifferentialInverseKinematics(q, np.zeros(len(q)), V_WC, J, params)
            assert from_J.status == from_plant.status
            np.testing.assert_allclose(from_J.joint_velocities, from_plant.joint_velocities, atol=1e-9)


def test_the_carriers_kernels_turn_twists_between_frames_and_measure_the_model_camera():
    """world_twist and camera_twist against the Jacobian and R_WC directly; measured_motion
    against Drake's transforms: the model camera C is the true one T times X_TC, and its
    twist over a tick is the one that moved it."""
    scenario = load_scenario(UR)
    plant, _, robot = make_arm_plant(scenario)
    context = plant.CreateDefaultContext()
    q = np.array([0.3, -1.6, 1.6, -1.2, 0.02, 0.4])  # wrist 2 near its singularity: slowed
    plant.SetPositions(context, q)
    J, R_WC = camera_jacobian(plant, context, robot.camera), robot.camera.CalcRotationMatrixInWorld(context).matrix()
    twist = np.array([0.1, -0.2, 0.05, 0.01, 0.02, -0.03])
    room, V_WC = world_twist(J, R_WC, twist, reach(plant, robot.camera))
    assert 0.0 < room < SLOW_MANIPULABILITY
    np.testing.assert_allclose(V_WC, room / SLOW_MANIPULABILITY * np.concatenate((R_WC @ twist[:3], R_WC @ twist[3:])))
    qdot = np.linspace(-0.1, 0.1, 6)
    V = J @ qdot
    np.testing.assert_allclose(camera_twist(J, qdot, R_WC), np.concatenate((R_WC.T @ V[:3], R_WC.T @ V[3:])))

    X_WC0 = RigidTransform(RotationMatrix.MakeXRotation(0.3), [0.1, -0.2, 0.5])
    X_TC = RigidTransform(RotationMatrix.MakeZRotation(0.05), [0.004, -0.003, 0.01])
    moved = np.array([0.2, -0.1, 0.3, 0.02, 0.01, -0.04])
    X_WC1 = integrate_body_twist(X_WC0, moved, 0.05)
    X_WT1 = X_WC1 @ X_TC.inverse()
    planned = moved * 1.01
    measured = np.concatenate((X_WC0.GetAsMatrix34().ravel(), np.zeros(6), planned))
    pose, achieved, follows_plan = measured_motion(
        measured, X_WT1.GetAsMatrix34().ravel(), np.ascontiguousarray(X_TC.GetAsMatrix34()), planned, 0.05
    )
    np.testing.assert_allclose(pose.reshape(3, 4), X_WC1.GetAsMatrix34(), atol=1e-14)
    np.testing.assert_allclose(achieved, moved, atol=1e-12)
    assert follows_plan
    reversed_plan = np.concatenate((measured[:18], -planned))  # planned backwards, before and now
    _, _, follows_other = measured_motion(
        reversed_plan, X_WT1.GetAsMatrix34().ravel(), np.ascontiguousarray(X_TC.GetAsMatrix34()), -planned, 0.05
    )
    assert not follows_other and not follows(achieved, -planned, -planned)
    np.testing.assert_allclose(body_twist(X_WC0.GetAsMatrix34(), X_WC1.GetAsMatrix34(), 0.05), achieved, atol=1e-14)


def test_a_start_whose_way_leaves_the_arms_reach_is_told_at_the_start_and_the_arm_stops_on_it():
    """Start 73 of sweep_arm.yaml on the UR-like arm, rotated 178 deg: the servo's backward
    motion (S3) takes the camera farther than the arm reaches. The preview says so at the
    start (path_room 0), and the arm stops with the elbow straight (singular), every
    point in view."""
    sweep, bases = load_sweep(DIAGRAMS / "sweep_arm.yaml")
    name = next(robot for robot in bases if robot.startswith("ur"))
    trial = Trial(73, "switching", robot=name, pixel_noise=sweep.pixel_noise[0], latency=sweep.latency[0])
    scenario = trial_scenario(bases[name], sweep, trial)
    trajectory = simulate(scenario, until_settled=True)
    summary = summarize(trajectory, scenario)
    assert summary["path_room"] == 0.0
    assert summary["robot_status"] == "singular" and summary["fov_kept"] and not summary["converged"]
    assert summary["ticks"]["S3"] > 0 and abs(trajectory.arm.q[-1][2]) < 0.1  # the elbow straight
    assert "leaves what the arm can follow" in format_summary(summary)


def test_a_carrier_that_departs_says_so_on_that_tick_and_the_servo_holds_with_every_point_in_view():
    """A soft arm (PD gains a tenth of the shipped ones) lags so that its camera's motion
    over a tick leaves the plan: its status says so on that tick, and the servo, told on
    the same tick, holds; the run ends there with every point in view."""
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    scenario.robot.joint_stiffness, scenario.robot.joint_damping = 400.0, 40.0
    trajectory = simulate(scenario)
    summary = summarize(trajectory, scenario)
    status = trajectory.carrier_status
    k = int(np.flatnonzero(status != CarrierStatus.OK)[0])
    assert status[k] == CarrierStatus.DEPARTED and k == len(trajectory.time) - 1  # the run ends on that tick
    # Where the run's own twists say it departs: the achieved twist over the tick before
    # row j against the twists told for that tick and the one before (nothing limits the
    # plan here: it is the command).
    told = np.vstack((np.zeros(6), np.hstack((trajectory.omega, trajectory.v))))  # told[j]: held over tick j - 1..j
    achieved = np.hstack((trajectory.arm.omega_achieved, trajectory.arm.v_achieved))
    first = next(j for j in range(1, len(achieved)) if not follows(achieved[j], told[j], told[j - 1]))
    assert first == k
    assert trajectory.state[k] == 5  # HOLD
    np.testing.assert_array_equal(np.hstack((trajectory.omega[k], trajectory.v[k])), np.zeros(6))
    assert summary["fov_kept"] and summary["min_margin_px"] > 0
    assert summary["robot_status"] == "departed" and summary["stop_reason"] == STOP_REASONS[CarrierStatus.DEPARTED]


def _near_singular_ur():
    """The UR-like arm with its wrist 2 at 0.25 rad from its singularity, and the camera
    twist (in C) that turns wrist 2 toward it at 0.05 rad/s."""
    scenario = load_scenario(UR)
    plant, _, robot = make_arm_plant(scenario)
    q0 = np.array([0.3, -1.6, 1.6, -1.2, 0.25, 0.4])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    X_WC = robot.camera.CalcPoseInWorld(context)
    J = camera_jacobian(plant, context, robot.camera)
    V_WC = J @ np.array([0, 0, 0, 0, -0.05, 0])
    R_CW = X_WC.rotation().matrix().T
    twist = np.concatenate((R_CW @ V_WC[:3], R_CW @ V_WC[3:]))
    angle_axis = X_WC.rotation().ToAngleAxis()
    scenario.initial_camera.rotation = (angle_axis.angle() * angle_axis.axis()).tolist()
    scenario.initial_camera.position = X_WC.translation().tolist()
    scenario.robot.initial_joints = q0.tolist()
    return scenario, twist


def test_slowing_near_a_singularity_keeps_the_direction():
    scenario, twist = _near_singular_ur()
    simulator, body, context = carrier_with_constant_twist(arm_carrier(scenario, period=0.05), twist)
    speeds, statuses = [], []
    for k in range(1, 401):
        simulator.AdvanceTo(0.05 * k)
        achieved = body.GetOutputPort("achieved_twist").Eval(context)
        statuses.append(int(body.GetOutputPort("status").Eval(context)[0]))
        if statuses[-1] != CarrierStatus.OK:
            break
        if k > 2:  # past the start from rest
            cosine = achieved @ twist / (np.linalg.norm(achieved) * np.linalg.norm(twist))
            assert cosine > 0.999, (k, achieved, twist)
        speeds.append(np.linalg.norm(achieved))
    speeds = np.array(speeds)
    # It slowed down as it came near (a tenth of the commanded speed and less), and
    # stopped short of the singularity, saying so.
    assert speeds[-1] < 0.1 * np.linalg.norm(twist) and speeds[2] > 0.5 * np.linalg.norm(twist)
    assert statuses[-1] == CarrierStatus.SINGULAR
    q = body.GetOutputPort("state").Eval(context)[:6]
    plant, _, robot = make_arm_plant(scenario)
    assert 0.0 < _room(plant, robot, q) < 1.5 * STOP_MANIPULABILITY
    assert q[4] > 0.0  # short of it


# Commands and calibration


def test_rate_limited_moves_each_part_at_most_the_bound_along_the_change():
    previous = np.array([0.2, 0.0, 0.0, 0.0, 0.01, 0.0])
    wanted = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.05])
    limited = rate_limited(wanted, previous, 0.5, 0.25, 0.05)
    np.testing.assert_allclose(limited[:3], [0.175, 0.0, 0.0])  # 0.025 rad/s closer, along the change
    change = limited[3:] - previous[3:]
    assert np.linalg.norm(change) == pytest.approx(0.0125)
    np.testing.assert_allclose(
        change / np.linalg.norm(change), (wanted[3:] - previous[3:]) / np.linalg.norm(wanted[3:] - previous[3:])
    )
    np.testing.assert_array_equal(rate_limited(previous + 1e-3, previous, 0.5, 0.25, 0.05), previous + 1e-3)


# On the arm, 0.5 rad/s^2 and 0.25 m/s^2 take this start's slower way into a joint limit,
# where the carrier stops it safely (every point kept): the arm's way is not the bound's.
@pytest.mark.parametrize("name, bound", [("example2.yaml", [0.5, 0.25]), ("arm_example2.yaml", [0.75, 0.35])])
def test_the_acceleration_bound_holds_and_every_point_stays_in_view(name, bound):
    """Example 2 with a controller.max_acceleration below the default: the commanded
    twist never changes faster, Table I sees each point where the blend will carry it, so
    that S3 comes early enough: every point kept (with no anticipation, a rotation of 0.25
    rad/s blended to rest at 0.5 rad/s^2 goes on for 0.25 s, 20 px, past the 10 px of the
    bands)."""
    scenario = load_scenario(DIAGRAMS / name)
    scenario.controller.max_acceleration = bound
    trajectory = simulate(scenario, until_settled=True)
    summary = summarize(trajectory, scenario)
    assert summary["peak_commanded_acceleration_rotation"] <= bound[0] + 1e-9
    assert summary["peak_commanded_acceleration_translation"] <= bound[1] + 1e-9
    assert summary["fov_kept"] and summary["min_margin_px"] > 0
    assert summary["converged"]
    assert summary["ticks"]["S3"] > 0  # the backward motion came, blended
    # Against the same run without a bound: far smaller accelerations, no more switches.
    unbounded = load_scenario(DIAGRAMS / name)
    unbounded.controller.max_acceleration = None
    free = summarize(simulate(unbounded, until_settled=True), unbounded)
    assert free["peak_commanded_acceleration_rotation"] > 4.0
    assert summary["switches"] <= free["switches"] + 2


def test_the_cbf_law_keeps_its_margin_under_the_acceleration_bound():
    """The filter's rows, with the bound, are those of the points where the present and
    the nominal motion, blended to rest, will carry them: the rate limit after it no
    longer eats its margin (without the anticipation the closest point came to 2.6 px of
    a 5 px margin; without the bound, 5.2 px)."""
    scenario = load_scenario(DIAGRAMS / "example2_cbf.yaml")
    scenario.controller.max_acceleration = [0.5, 0.25]
    summary = summarize(simulate(scenario, until_settled=True), scenario)
    assert summary["peak_commanded_acceleration_rotation"] <= 0.5 + 1e-9
    assert summary["peak_commanded_acceleration_translation"] <= 0.25 + 1e-9
    assert summary["min_margin_px"] >= 0.9 * scenario.controller.cbf.margin
    assert summary["converged"] and summary["ticks"]["FILTERED"] > 0


def test_the_hand_eye_error_moves_only_the_true_mount():
    """With a hand-eye error the camera the carrier outputs (what the camera sees) is the
    model's camera moved by the error; the joints, which the model drives, move exactly as
    without it."""
    scenario = _seconds(load_scenario(DIAGRAMS / "arm_example2.yaml"), 1.0)
    erred = _seconds(load_scenario(DIAGRAMS / "arm_example2.yaml"), 1.0)
    erred.robot.hand_eye_error = HandEyeErrorConfig(translation=[0.004, -0.003, 0.01], rotation=[0.02, -0.03, 0.04])
    twist = np.array([0.02, -0.05, 0.03, 0.01, -0.005, 0.008])
    runs = []
    for s in (scenario, erred):
        simulator, body, context = carrier_with_constant_twist(arm_carrier(s, period=0.05), twist)
        simulator.AdvanceTo(1.0)
        state = body.GetOutputPort("state").Eval(context).copy()
        runs.append((state, RigidTransform(body.GetOutputPort("X_WC").Eval(context)), body, context))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])  # the same joints
    X_CT = hand_eye_transform(erred.robot.hand_eye_error)
    X_expected = runs[0][1] @ X_CT
    np.testing.assert_allclose(runs[1][1].GetAsMatrix34(), X_expected.GetAsMatrix34(), atol=1e-12)
    # The achieved twist is the model camera's (the robot knows no better), composed from
    # the true camera's pose: the same to round-off.
    np.testing.assert_allclose(
        runs[0][2].GetOutputPort("achieved_twist").Eval(runs[0][3]),
        runs[1][2].GetOutputPort("achieved_twist").Eval(runs[1][3]),
        rtol=0,
        atol=1e-12,
    )


def test_a_hand_eye_error_of_3_deg_and_15_mm_keeps_every_point_and_converges():
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    rotation = np.radians(3.0) * np.array([0.0, 0.6, 0.8])
    scenario.robot.hand_eye_error = HandEyeErrorConfig(translation=[0.009, 0.0, 0.012], rotation=rotation.tolist())
    trajectory = simulate(scenario, until_settled=True)
    summary = summarize(trajectory, scenario)
    assert summary["fov_kept"] and summary["converged"]
    # The true camera reaches the desired view (W), where the model's camera is off by the error.
    assert summary["final_position_error"] < 2e-3
    R_WC = RotationMatrix(trajectory.camera_rotation[-1])
    assert R_WC.ToAngleAxis().angle() < np.radians(0.1)
