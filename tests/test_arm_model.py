import re

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers.pa10 import CAMERA_FRAME, JOINTS, MODELS, add_pa10

SHOULDER_HEIGHT = 0.317  # [m] base to the S2 axis
REACH = 0.450 + 0.480 + 0.070 + 0.05  # [m] S2 axis to the camera: upper arm, forearm, wrist, camera offset
X_WB = RigidTransform(RotationMatrix.MakeZRotation(0.3), [0.5, -0.2, 0.1])


def _arm():
    plant = MultibodyPlant(time_step=0.001)
    model = add_pa10(plant, X_WB)
    plant.Finalize()
    return plant, model, plant.CreateDefaultContext()


def _pose_in_base(plant, model, context, frame_name, q=None):
    """Pose [m] of the named frame in the base frame B at joint angles q [rad] (default zero)."""
    plant.SetPositions(context, model, np.zeros(6) if q is None else q)
    return plant.GetFrameByName(frame_name, model).CalcPose(context, plant.GetFrameByName("base", model))


def test_model_needs_nothing_from_the_network():
    # Drake's own models (package drake_models) are downloaded on first use; the arm must
    # need none of them: it loads with that package removed from the parser's map, and
    # every package:// URL in it names the shipped package.
    urdf = (MODELS / "pa10" / "pa10.urdf").read_text()
    assert set(re.findall(r"package://([^/]+)/", urdf)) <= {"drake_vs_models"}
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.001)
    parser = Parser(plant)
    parser.package_map().Remove("drake_models")
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    (model,) = parser.AddModelsFromUrl("package://drake_vs_models/pa10/pa10.urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.Finalize()
    assert plant.num_positions(model) == 6


def test_six_actuated_revolute_joints_with_finite_limits():
    plant, model, _ = _arm()
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(model) if plant.get_joint(i).num_velocities() > 0]
    assert [j.name() for j in joints] == list(JOINTS)
    assert plant.num_positions(model) == 6
    for joint in joints:
        assert joint.type_name() == "revolute"
        limits = [joint.position_lower_limits(), joint.position_upper_limits()]
        limits += [joint.velocity_lower_limits(), joint.velocity_upper_limits()]
        assert np.all(np.isfinite(limits)), joint.name()
        assert joint.position_lower_limits()[0] < 0 < joint.position_upper_limits()[0], joint.name()
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model)]
    assert sorted(a.joint().name() for a in actuators) == sorted(JOINTS)
    assert all(0 < a.effort_limit() < np.inf for a in actuators)


def test_base_is_welded_at_X_WB():
    plant, model, context = _arm()
    X_WBase = plant.GetFrameByName("base", model).CalcPoseInWorld(context)
    np.testing.assert_allclose(X_WBase.GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)


def test_camera_at_zero_configuration_points_straight_up():
    plant, model, context = _arm()
    X_BC = _pose_in_base(plant, model, context, CAMERA_FRAME)
    np.testing.assert_allclose(X_BC.translation(), [0, 0, 1.317 + 0.05], atol=1e-9)
    np.testing.assert_allclose(X_BC.rotation().matrix(), np.eye(3), atol=1e-9)


def test_positive_S2_tips_the_arm_toward_base_x():
    plant, model, context = _arm()
    q = np.zeros(6)
    q[JOINTS.index("S2")] = np.pi / 2
    X_BC = _pose_in_base(plant, model, context, CAMERA_FRAME, q)
    # Turning +90 deg about the base y axis at the shoulder lays the arm along +x at shoulder height,
    # the optical axis (camera z) along base +x.
    np.testing.assert_allclose(X_BC.translation(), [REACH, 0, SHOULDER_HEIGHT], atol=1e-9)
    np.testing.assert_allclose(X_BC.rotation().matrix(), RotationMatrix.MakeYRotation(np.pi / 2).matrix(), atol=1e-9)


def test_total_mass_is_plausible():
    plant, model, context = _arm()
    assert 20 < plant.CalcTotalMass(context, [model]) < 60


def test_reach_from_shoulder_to_camera():
    plant, model, context = _arm()
    X_BC = _pose_in_base(plant, model, context, CAMERA_FRAME)
    X_BS = plant.GetJointByName("S2", model).frame_on_child().CalcPose(context, plant.GetFrameByName("base", model))
    np.testing.assert_allclose(X_BS.translation(), [0, 0, SHOULDER_HEIGHT], atol=1e-9)
    assert np.linalg.norm(X_BC.translation() - X_BS.translation()) == pytest.approx(REACH, abs=1e-9)
