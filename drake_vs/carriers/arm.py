"""The eye-in-hand arm carrier: a MultibodyPlant PA10-like arm carrying the servo's camera.

The plant's world frame W is the desired camera frame. Its joints are PD-controlled
actuators with gravity compensated by inverse dynamics; the servo's camera twist goes
through Drake's differential IK to the commanded joint positions, and the camera pose
it outputs is the one measured from the plant's state.
"""

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers import Carrier
from drake_vs.carriers.arm_systems import ArmCamera, CameraTwistToJoints
from drake_vs.carriers.pa10 import CAMERA_FRAME, add_pa10
from drake_vs.results.trajectory import ArmRecord
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.schema import Scenario

GRAVITY = 9.81  # m/s^2
TARGET_SPHERE_RADIUS = 0.006  # m
IK_ATTEMPTS = 30


def make_arm_plant(scenario: Scenario, builder: DiagramBuilder = None):
    """The arm (and, in a diagram, the target points as small spheres) in a finalized plant.

    With a builder: (plant, scene_graph, model) added to it; without: a standalone
    control plant (plant, None, model), the arm alone, for inverse dynamics and IK.
    """
    robot = scenario.robot
    if builder is None:
        plant, scene_graph = MultibodyPlant(robot.plant.time_step), None
    else:
        plant, scene_graph = AddMultibodyPlant(robot.plant, builder)
    X_WB = scenario.X_WB()
    model = add_pa10(plant, X_WB)
    plant.mutable_gravity_field().set_gravity_vector(X_WB.rotation() @ np.array([0.0, 0.0, -GRAVITY]))
    if builder is not None:
        gains = PdControllerGains(p=robot.joint_stiffness, d=robot.joint_damping)
        for i in range(plant.num_actuators()):  # GetJointActuatorIndices is empty before Finalize
            plant.get_mutable_joint_actuator(JointActuatorIndex(i)).set_controller_gains(gains)
        for i, p_WP in enumerate(scenario.points()):
            plant.RegisterVisualGeometry(
                plant.world_body(),
                RigidTransform(p_WP),
                Sphere(TARGET_SPHERE_RADIUS),
                f"target_point_{i}",
                np.array([0.9, 0.1, 0.1, 1.0]),
            )
    plant.Finalize()
    return plant, scene_graph, model


def initial_joints(scenario: Scenario, plant: MultibodyPlant) -> np.ndarray:
    """The arm's initial configuration q [rad]: robot.initial_joints (which must place the
    camera at initial_camera, within 1 mm and 1 mrad), or the joint-limited IK solution
    placing it there (seeded random restarts)."""
    X_WC = scenario.X_WC_initial()
    camera = plant.GetFrameByName(CAMERA_FRAME)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if scenario.robot.initial_joints is not None:
        q = np.asarray(scenario.robot.initial_joints, dtype=float)
        if np.any(q < lower) or np.any(q > upper):
            raise ScenarioError("robot.initial_joints are outside the arm's joint limits")
        # initial_camera stays the one description of the start (the checks read it).
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, q)
        X_error = X_WC.InvertAndCompose(camera.CalcPoseInWorld(context))
        if np.linalg.norm(X_error.translation()) > 1e-3 or X_error.rotation().ToAngleAxis().angle() > 1e-3:
            raise ScenarioError("robot.initial_joints do not place the camera at initial_camera")
        return q
    rng = np.random.default_rng(scenario.simulation.seed)
    for _ in range(IK_ATTEMPTS):
        ik = InverseKinematics(plant)
        ik.AddPositionConstraint(camera, np.zeros(3), plant.world_frame(), X_WC.translation(), X_WC.translation())
        ik.AddOrientationConstraint(plant.world_frame(), X_WC.rotation(), camera, RigidTransform().rotation(), 1e-6)
        ik.prog().SetInitialGuess(ik.q(), rng.uniform(0.8 * lower, 0.8 * upper))
        result = Solve(ik.prog())
        if result.is_success():
            return result.GetSolution(ik.q())
    raise ScenarioError("the arm cannot reach initial_camera (inverse kinematics found no solution)")


def arm_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The arm carrier (see drake_vs.carriers): the plant, its PD and gravity-compensation
    control, and the differential IK from the commanded twist held for `period` [s]. Logs the arm's ``state``
    [q; v] and the camera's achieved ``twist`` for its ArmRecord."""
    builder = DiagramBuilder()
    plant, scene_graph, model = make_arm_plant(scenario, builder)
    control_plant, _, _ = make_arm_plant(scenario)
    q0 = initial_joints(scenario, control_plant)
    plant.SetDefaultPositions(model, q0)
    gravity = builder.AddNamedSystem(
        "gravity_compensation",
        InverseDynamics(control_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
    )
    builder.Connect(plant.get_state_output_port(model), gravity.get_input_port_estimated_state())
    builder.Connect(gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(model))
    camera = builder.AddNamedSystem("arm_camera", ArmCamera(plant, plant.GetFrameByName(CAMERA_FRAME)))
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), camera.GetInputPort("body_spatial_velocities"))
    diff_ik = builder.AddNamedSystem(
        "diff_ik",
        CameraTwistToJoints(control_plant, control_plant.GetFrameByName(CAMERA_FRAME), q0, period),
    )
    builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(model))
    builder.ExportInput(diff_ik.GetInputPort("twist"), "twist")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(diff_ik.GetOutputPort("status"), "status")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_state_output_port(model), "state")
    builder.ExportOutput(camera.GetOutputPort("twist"), "achieved_twist")
    diagram = builder.Build()
    diagram.set_name("arm")
    X_WB = scenario.X_WB()
    nq = plant.num_positions(model)

    def record(rows: dict, status: int) -> ArmRecord:
        return ArmRecord(
            q=rows["state"][:, :nq].copy(),
            omega_achieved=rows["achieved_twist"][:, :3].copy(),
            v_achieved=rows["achieved_twist"][:, 3:].copy(),
            robot_status=status,
            base_position=X_WB.translation().copy(),
            base_rotation=X_WB.rotation().matrix().copy(),
        )

    return Carrier(diagram, logged=("state", "achieved_twist"), record=record, X_UW=X_WB.inverse())
