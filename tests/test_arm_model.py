"""The shipped robot models: the PA10-like 6-DOF arm, the 7-DOF arm and the UR5e-like
arm, each loaded as a scenario describes it (model directives) and needing nothing from
the network; the UR5e-like arm against UR5e's published Denavit-Hartenberg parameters."""

import re

import numpy as np
import pytest
from pydrake.common.schema import Transform
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import AddModel, AddWeld, ModelDirective, Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers.robot import MODELS, add_robot, check_robot, joint_names
from drake_vs.scenario.schema import RobotConfig

X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.3), [0.5, -0.2, 0.1])
# name: (joints base to flange, pitch joint nearest the base, base to that axis [m],
#        that axis to the camera at q = 0 [m], flange height at q = 0 [m])
MODELS_SHIPPED = {
    "pa10": (("S1", "S2", "E1", "E2", "W1", "W2"), "S2", 0.317, 0.450 + 0.480 + 0.070 + 0.05, 1.317),
    "arm7": (("A1", "A2", "A3", "A4", "A5", "A6", "A7"), "A2", 0.35, 0.40 + 0.39 + 0.08 + 0.05, 1.22),
}
CAMERA_OFFSET = 0.05  # m beyond the flange
UR_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
JOINTS = {name: joints for name, (joints, *_) in MODELS_SHIPPED.items()} | {"ur_like": UR_JOINTS}
# UR5e's published Denavit-Hartenberg parameters (Universal Robots, "DH parameters for
# calculations of kinematics and dynamics"): d, a [m] and alpha [rad] of each joint.
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


def _robot(name):
    """The model welded at X_WB, as a robot section describes it: (plant, robot, context)."""
    config = RobotConfig(
        directives=[
            ModelDirective(add_model=AddModel(name=name, file=f"package://drake_vs_models/{name}/{name}.urdf")),
            ModelDirective(add_weld=AddWeld(parent="world", child=f"{name}::base", X_PC=Transform(X_WB))),
        ]
    )
    plant = MultibodyPlant(time_step=0.001)
    robot = add_robot(plant, config)
    plant.Finalize()
    check_robot(plant, robot)
    return plant, robot, plant.CreateDefaultContext()


def _pose_in_base(plant, robot, context, q=None):
    """Pose [m] of the camera frame in the base frame at joint angles q [rad] (default zero)."""
    plant.SetPositions(context, robot.model, np.zeros(plant.num_positions()) if q is None else q)
    return robot.camera.CalcPose(context, plant.GetFrameByName("base", robot.model))


@pytest.mark.parametrize("name", JOINTS)
def test_model_needs_nothing_from_the_network(name):
    # Drake's own models (package drake_models) are downloaded on first use; the arms must
    # need none of them: each loads with that package removed from the parser's map, and
    # every package:// URL in it names the shipped package.
    urdf = (MODELS / name / f"{name}.urdf").read_text()
    assert set(re.findall(r"package://([^/]+)/", urdf)) <= {"drake_vs_models"}
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.001)
    parser = Parser(plant)
    parser.package_map().Remove("drake_models")
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    (model,) = parser.AddModelsFromUrl(f"package://drake_vs_models/{name}/{name}.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.Finalize()
    assert plant.num_positions(model) == len(JOINTS[name])


@pytest.mark.parametrize("name", JOINTS)
def test_actuated_revolute_joints_with_finite_limits(name):
    plant, robot, _ = _robot(name)
    names = JOINTS[name]
    assert joint_names(plant, robot.model) == list(names)
    for joint in (plant.GetJointByName(j, robot.model) for j in names):
        assert joint.type_name() == "revolute"
        limits = [joint.position_lower_limits(), joint.position_upper_limits()]
        limits += [joint.velocity_lower_limits(), joint.velocity_upper_limits()]
        assert np.all(np.isfinite(limits)), joint.name()
        assert joint.position_lower_limits()[0] < 0 < joint.position_upper_limits()[0], joint.name()
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(robot.model)]
    assert sorted(a.joint().name() for a in actuators) == sorted(names)
    assert all(0 < a.effort_limit() < np.inf for a in actuators)


@pytest.mark.parametrize("name", JOINTS)
def test_base_is_welded_where_the_directives_say(name):
    plant, robot, context = _robot(name)
    X_WBase = plant.GetFrameByName("base", robot.model).CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WBase.GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)


@pytest.mark.parametrize("name", MODELS_SHIPPED)
def test_camera_at_zero_configuration_points_straight_up(name):
    plant, robot, context = _robot(name)
    X_BC = _pose_in_base(plant, robot, context)
    np.testing.assert_allclose(X_BC.translation(), [0, 0, MODELS_SHIPPED[name][4] + CAMERA_OFFSET], atol=1e-9)
    np.testing.assert_allclose(X_BC.rotation().matrix(), np.eye(3), atol=1e-9)


@pytest.mark.parametrize("name", MODELS_SHIPPED)
def test_the_first_pitch_joint_tips_the_arm_toward_base_x(name):
    names, pitch, shoulder_height, reach, _ = MODELS_SHIPPED[name]
    plant, robot, context = _robot(name)
    q = np.zeros(len(names))
    q[names.index(pitch)] = np.pi / 2
    X_BC = _pose_in_base(plant, robot, context, q)
    # Turning +90 deg about the base y axis at the shoulder lays the arm along +x at shoulder height,
    # the optical axis (camera z) along base +x.
    np.testing.assert_allclose(X_BC.translation(), [reach, 0, shoulder_height], atol=1e-9)
    np.testing.assert_allclose(X_BC.rotation().matrix(), RotationMatrix.MakeYRotation(np.pi / 2).matrix(), atol=1e-9)


@pytest.mark.parametrize("name", JOINTS)
def test_total_mass_is_plausible(name):
    plant, robot, context = _robot(name)
    assert 15 < plant.CalcTotalMass(context, [robot.model]) < 60


def _dh_flange(q) -> np.ndarray:
    """The flange pose in the base frame (4, 4) by UR5e's Denavit-Hartenberg chain: each
    joint Rot_z(q) Trans_z(d) Trans_x(a) Rot_x(alpha)."""
    X = np.eye(4)
    for q_i, d, a, alpha in zip(q, UR5E_D, UR5E_A, UR5E_ALPHA, strict=True):
        c, s, ca, sa = np.cos(q_i), np.sin(q_i), np.cos(alpha), np.sin(alpha)
        X = X @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]])
    return X


def test_the_ur_like_arm_has_ur5e_kinematics():
    """At random joint angles the camera, 0.05 m beyond the flange along its z, is where
    UR5e's published Denavit-Hartenberg chain puts it; the joints turn +-2 pi (the elbow
    +-pi)."""
    plant, robot, context = _robot("ur_like")
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (10, 6)):
        X_BF = _dh_flange(q)
        X_FC = np.eye(4)
        X_FC[2, 3] = CAMERA_OFFSET
        X_BC = X_BF @ X_FC
        np.testing.assert_allclose(_pose_in_base(plant, robot, context, q).GetAsMatrix4(), X_BC, atol=1e-9)
    upper = [plant.GetJointByName(j, robot.model).position_upper_limits()[0] for j in UR_JOINTS]
    np.testing.assert_allclose(upper, [2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi], rtol=1e-5)
