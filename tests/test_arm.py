"""The eye-in-hand arm: differential IK, the arm examples, the safe stop, and Meshcat."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from browser import SCENE_MIN_COLOURS, rendered_colours, screenshot
from conftest import DIAGRAMS, ROOT, carrier_with_constant_twist, joint_limit_start
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.carriers import build_carrier
from drake_vs.carriers.arm import arm_carrier, initial_joints, make_arm_plant
from drake_vs.core.motion import integrate_body_twist
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.results.trajectory import ArmRecord, CarrierStatus
from drake_vs.scenario import ScenarioError, load_scenario


@pytest.mark.parametrize("name", ["example2.yaml", "arm_example2.yaml"])
def test_every_carrier_has_the_same_ports(name):
    carrier = build_carrier(load_scenario(DIAGRAMS / name), period=0.05)
    diagram = carrier.diagram
    assert [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())] == ["twist"]
    assert diagram.GetOutputPort("X_WC").Allocate().get_value().__class__ is RigidTransform
    assert diagram.GetOutputPort("status").size() == 1
    assert all(diagram.HasOutputPort(logged) for logged in carrier.logged)


@pytest.mark.parametrize("name", ["example2.yaml", "arm_example2.yaml"])
def test_carriers_follow_a_commanded_camera_twist(name):
    scenario = load_scenario(DIAGRAMS / name)
    twist = np.array([0.02, -0.05, 0.03, 0.01, -0.005, 0.008])  # rad/s, m/s in the camera frame
    simulator, body, context = carrier_with_constant_twist(build_carrier(scenario, period=0.05), twist)
    X_start = RigidTransform(body.GetOutputPort("X_WC").Eval(context))  # a copy: Eval returns the cached value
    simulator.AdvanceTo(2.0)
    # Over the tick before, the camera moved as told (the arm: within its tracking, 2e-4).
    np.testing.assert_allclose(body.GetOutputPort("achieved_twist").Eval(context), twist, atol=2e-4)
    expected = integrate_body_twist(X_start, twist, 2.0)
    X_end = body.GetOutputPort("X_WC").Eval(context)
    # 26 mm travelled; the arm's differential IK integrates joint velocities once per tick.
    np.testing.assert_allclose(X_end.translation(), expected.translation(), atol=1e-3)
    assert body.GetOutputPort("status").Eval(context)[0] == CarrierStatus.OK


def test_a_joint_limit_stops_the_arm_safely():
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    control_plant, _, _ = make_arm_plant(scenario)
    # Spinning about the optical axis turns the last joint (W2) until it reaches its limit.
    simulator, body, context = carrier_with_constant_twist(arm_carrier(scenario, period=0.05), [0, 0, 1.0, 0, 0, 0])
    simulator.AdvanceTo(15.0)
    assert body.GetOutputPort("status").Eval(context)[0] == CarrierStatus.STUCK
    state = body.GetOutputPort("state").Eval(context)
    q, v = state[:6], state[6:]
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert np.all(q <= control_plant.GetPositionUpperLimits() + 1e-3)
    assert np.all(q >= control_plant.GetPositionLowerLimits() - 1e-3)
    assert np.abs(v).max() < 1e-3  # stopped


@pytest.mark.parametrize("name", ["arm_example2.yaml", "arm7_example2.yaml"])
def test_the_achieved_twist_is_the_motion_of_the_camera_over_each_tick(name):
    """The carrier's achieved twist at each logged tick, held for a period from the camera's
    pose at the tick before, gives its pose at this tick (the camera's true poses, which
    the model's are without a hand-eye error): what the servo predicts the points with."""
    scenario = load_scenario(DIAGRAMS / name)
    trajectory = simulate(
        dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, duration=10.0))
    )
    twists = np.hstack((trajectory.arm.omega_achieved, trajectory.arm.v_achieved))
    for k in range(1, len(trajectory.time)):
        X_before = RigidTransform(RotationMatrix(trajectory.camera_rotation[k - 1]), trajectory.camera_position[k - 1])
        X = integrate_body_twist(X_before, twists[k], 0.05)
        np.testing.assert_allclose(X.translation(), trajectory.camera_position[k], atol=1e-9)
        np.testing.assert_allclose(X.rotation().matrix(), trajectory.camera_rotation[k], atol=1e-9)


@pytest.mark.parametrize(
    "name", ["arm_example1.yaml", "arm_example2.yaml", "arm_experiment.yaml", "arm7_example2.yaml"]
)
def test_arm_examples_keep_every_point_and_converge(name):
    scenario = load_scenario(DIAGRAMS / name)
    trajectory = simulate(scenario)
    summary = summarize(trajectory, scenario)
    assert summary["robot_status"] == "ok"
    assert summary["fov_kept"]
    assert summary["converged"]
    assert summary["assumption_1_held"]
    assert summary["final_position_error"] < 2e-3
    assert isinstance(trajectory.arm, ArmRecord)
    joints = 7 if name.startswith("arm7") else 6
    assert trajectory.arm.q.shape == (len(trajectory.time), joints)
    assert len(trajectory.arm.joint_names) == joints
    # The arm follows the servo: after each tick the achieved twist is the one commanded.
    commanded = np.hstack((trajectory.omega, trajectory.v))[:-1]
    achieved = np.hstack((trajectory.arm.omega_achieved, trajectory.arm.v_achieved))[1:]
    assert np.median(np.linalg.norm(achieved - commanded, axis=1)) < 1e-3
    if name != "arm_example1.yaml":
        assert summary["ticks"]["S3"] > 0


def test_the_differential_ik_is_solved_once_a_tick(monkeypatch):
    """The joint velocities are a cache of the held twist and the last tick's joints: the
    plant's steps in between (two a tick) must not make it solve again."""
    from drake_vs.carriers import arm_systems

    solves = []
    solve = arm_systems.DoDifferentialInverseKinematics
    monkeypatch.setattr(arm_systems, "DoDifferentialInverseKinematics", lambda *a: solves.append(1) or solve(*a))
    scenario = load_scenario(DIAGRAMS / "arm_example1.yaml")
    scenario.simulation.duration = 1.0
    trajectory = simulate(scenario)
    assert len(trajectory.time) == 20
    assert len(solves) <= len(trajectory.time) + 2  # and the start's


def test_the_arm_images_equal_the_free_flying_ones():
    # Scaling the scene uniformly (and the translation gains alike) leaves the images unchanged.
    arm = simulate(dataclasses.replace(load_scenario(DIAGRAMS / "arm_example1.yaml"), simulation=_seconds(20)))
    free = load_scenario(DIAGRAMS / "example1.yaml")
    free = simulate(dataclasses.replace(free, simulation=_seconds(20)))
    # The arm lags its command (the servo measures it at the tick, as a real arm's
    # encoders, a plant step behind the command), which delays a switch by a tick now and
    # then: its images follow the free-flying camera's path a few ticks behind. Each arm
    # image lies near that path: the closest free-flying image, its largest point
    # difference (measured: 0.48 px median, 1.16 px at most).
    arm_images = arm.image_points.reshape(len(arm.time), -1)
    free_images = free.image_points.reshape(len(free.time), -1)
    distance = np.array([np.abs(free_images - image).max(axis=1).min() for image in arm_images])
    assert np.median(distance) < 0.8  # px
    assert distance.max() < 2.0


def _seconds(duration):
    from drake_vs.scenario.schema import SimulationConfig

    return SimulationConfig(duration=duration)


def test_a_run_driven_into_a_joint_limit_ends_with_the_safe_status():
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    control_plant, _, robot = make_arm_plant(scenario)
    scenario.robot.initial_joints = joint_limit_start(scenario)
    trajectory = simulate(scenario)
    summary = summarize(trajectory, scenario)
    assert summary["robot_status"] == "stuck"
    assert trajectory.time[-1] < scenario.simulation.duration - 1.0  # the run ended early
    assert np.all(np.isfinite(trajectory.arm.q))
    assert np.all(np.isfinite(trajectory.camera_position))
    assert trajectory.arm.q[:, 5].min() >= control_plant.GetPositionLowerLimits()[5] - 1e-2


def test_initial_joints_that_miss_initial_camera_are_rejected():
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    control_plant, _, robot = make_arm_plant(scenario)
    q0, _ = initial_joints(scenario, control_plant, robot)
    q0[0] += 0.1  # another camera pose than initial_camera
    scenario.robot.initial_joints = q0.tolist()
    with pytest.raises(ScenarioError, match="initial_camera"):
        initial_joints(scenario, control_plant, robot)


def _blue_pixels(image):
    return int(np.count_nonzero((image[..., 2] > 0.6) & (image[..., 0] < 0.35) & (image[..., 1] < 0.5)))


def test_live_meshcat_shows_the_arm_and_the_camera(chromium, tmp_path):
    scenario = load_scenario(DIAGRAMS / "arm_example2.yaml")
    scenario.simulation.duration = 1.0
    meshcat = Meshcat()
    simulate(scenario, meshcat=meshcat)
    scene = screenshot(meshcat.web_url(), tmp_path / "live.png", binary=chromium)
    assert rendered_colours(scene) >= SCENE_MIN_COLOURS
    assert _blue_pixels(scene) > 200  # the frustum and the arm's base
    blank = screenshot(meshcat.web_url(), tmp_path / "blank.png", webgl=False, binary=chromium)
    assert rendered_colours(blank) < SCENE_MIN_COLOURS


def test_recorded_replay_opens_without_a_server(chromium, tmp_path):
    replay = tmp_path / "run.html"
    result = subprocess.run(
        [sys.executable, str(ROOT / "diagrams" / "simulate.py"), str(DIAGRAMS / "arm_example1.yaml")]
        + ["--duration", "2", "--out", str(tmp_path / "out"), "--record", str(replay)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["robot_status"] == "ok"
    html = replay.read_text()
    assert "<script" in html and 'src="http' not in html  # self-contained
    image = screenshot(replay.as_uri(), tmp_path / "replay.png", binary=chromium)  # the process has exited
    assert rendered_colours(image) >= SCENE_MIN_COLOURS
    assert _blue_pixels(image) > 200


def test_an_earlier_arm_file_with_robot_time_step_still_loads(tmp_path):
    text = (DIAGRAMS / "arm_example1.yaml").read_text()
    old = text.replace(
        "  plant:                      # Drake's MultibodyPlantConfig\n"
        "    time_step: 0.025          # s (the control period is a multiple)\n"
        "    discrete_contact_approximation: sap\n",
        "  time_step: 0.0125\n",
    )
    assert old != text
    (tmp_path / "old.yaml").write_text(old)
    robot = load_scenario(tmp_path / "old.yaml").robot
    assert robot.plant.time_step == 0.0125 and robot.time_step is None
    assert robot.plant.discrete_contact_approximation == "sap"
