"""The eye-in-hand arm carrier: a robot from the scenario's description carrying the camera.

The plant's world frame W is the desired camera frame. The robot's joints are
PD-controlled actuators with gravity compensated by inverse dynamics; the servo's camera
twist goes through Drake's differential IK to the commanded joint positions, and the
camera pose it outputs is the one measured from the plant's state. Any number of joints.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers import Carrier, upright
from drake_vs.carriers.arm_systems import ArmCamera, CameraTwistToJoints, achieved_twists, joint_middle, redundant
from drake_vs.carriers.renderer import add_renderer
from drake_vs.carriers.rendering import markers
from drake_vs.carriers.robot import Robot, add_robot, base_body, check_robot, drake_message, joint_names
from drake_vs.results.trajectory import ArmRecord
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.schema import Scenario

IK_ATTEMPTS = 30


def make_arm_plant(scenario: Scenario, builder: DiagramBuilder = None):
    """The robot (and, in a diagram, the target's markers, and a renderer for a rendered
    camera) in a finalized plant.

    With a builder: (plant, scene_graph, robot) added to it; without: a standalone
    control plant (plant, None, robot), the scene without the target, for inverse
    dynamics and IK.
    """
    try:
        plant, scene_graph, robot = _robot_plant(scenario, builder)
    except (RuntimeError, MemoryError) as e:  # Drake's checks of the plant and its model
        raise ScenarioError(f"robot: {drake_message(e)}") from None
    check_robot(plant, robot)
    return plant, scene_graph, robot


def _robot_plant(scenario: Scenario, builder: DiagramBuilder | None):
    config = scenario.robot
    if builder is None:
        plant, scene_graph = MultibodyPlant(config.plant.time_step), None
    else:
        plant, scene_graph = AddMultibodyPlant(config.plant, builder)
    robot = add_robot(plant, config)
    if builder is not None:
        gains = PdControllerGains(p=config.joint_stiffness, d=config.joint_damping)
        for i in range(plant.num_actuators()):  # GetJointActuatorIndices is empty before Finalize
            actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
            if actuator.model_instance() == robot.model:
                actuator.set_controller_gains(gains)
        for name, X_WP, shape, rgba in markers(scenario):
            plant.RegisterVisualGeometry(plant.world_body(), X_WP, shape, name, rgba)
        if scenario.camera.measurement == "rendered":
            add_renderer(scene_graph, scenario)
    plant.Finalize()
    return plant, scene_graph, robot


def initial_joints(scenario: Scenario, plant: MultibodyPlant, robot: Robot) -> np.ndarray:
    """The robot's initial configuration q [rad]: robot.initial_joints (which must place the
    camera at initial_camera, within 1 mm and 1 mrad), or the joint-limited IK solution
    placing it there (seeded random restarts; for a redundant robot, the one nearest the
    middle of its joint ranges). `plant` is the control plant."""
    X_WC = scenario.X_WC_initial()
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    if scenario.robot.initial_joints is not None:
        q = np.asarray(scenario.robot.initial_joints, dtype=float)
        if len(q) != plant.num_positions():
            names = " ".join(joint_names(plant, robot.model))
            raise ScenarioError(f"robot.initial_joints must have {plant.num_positions()} entries ({names})")
        if np.any(q < lower) or np.any(q > upper):
            raise ScenarioError("robot.initial_joints are outside the robot's joint limits")
        # initial_camera stays the one description of the start (the checks read it).
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, q)
        X_error = X_WC.InvertAndCompose(robot.camera.CalcPoseInWorld(context))
        if np.linalg.norm(X_error.translation()) > 1e-3 or X_error.rotation().ToAngleAxis().angle() > 1e-3:
            raise ScenarioError("robot.initial_joints do not place the camera at initial_camera")
        return q
    rng = np.random.default_rng(scenario.simulation.seed)
    # Starts inside the limits; a joint without limits starts within a turn.
    start_low = np.where(np.isfinite(lower), 0.8 * lower, -np.pi)
    start_high = np.where(np.isfinite(upper), 0.8 * upper, np.pi)
    # A redundant robot reaches the camera pose in many ways: the one nearest the middle
    # of its joint ranges, each joint weighted by its half range.
    half_range = np.where(np.isfinite(upper - lower), 0.5 * (upper - lower), np.pi)
    centring = (np.diag(half_range**-2.0), joint_middle(plant)) if redundant(plant) else None
    for _ in range(IK_ATTEMPTS):
        ik = InverseKinematics(plant)
        ik.AddPositionConstraint(robot.camera, np.zeros(3), plant.world_frame(), X_WC.translation(), X_WC.translation())
        ik.AddOrientationConstraint(
            plant.world_frame(), X_WC.rotation(), robot.camera, RigidTransform().rotation(), 1e-6
        )
        if centring is not None:
            ik.prog().AddQuadraticErrorCost(*centring, ik.q())
        ik.prog().SetInitialGuess(ik.q(), rng.uniform(start_low, start_high))
        result = Solve(ik.prog())
        if result.is_success():
            return result.GetSolution(ik.q())
    raise ScenarioError("the robot cannot reach initial_camera (inverse kinematics found no solution)")


def arm_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The arm carrier (see drake_vs.carriers): the plant, its PD and gravity-compensation
    control, and the differential IK from the commanded twist held for `period` [s]. Logs
    the robot's ``state`` [q; v], from which its ArmRecord has the joints and the camera's
    achieved twists."""
    builder = DiagramBuilder()
    plant, scene_graph, robot = make_arm_plant(scenario, builder)
    control_plant, _, control_robot = make_arm_plant(scenario)
    q0 = initial_joints(scenario, control_plant, control_robot)
    plant.SetDefaultPositions(robot.model, q0)
    gravity = builder.AddNamedSystem(
        "gravity_compensation",
        InverseDynamics(control_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
    )
    builder.Connect(plant.get_state_output_port(robot.model), gravity.get_input_port_estimated_state())
    builder.Connect(gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(robot.model))
    camera = builder.AddNamedSystem("arm_camera", ArmCamera(plant, robot.camera))
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    diff_ik = builder.AddNamedSystem("diff_ik", CameraTwistToJoints(control_plant, control_robot.camera, q0, period))
    builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(robot.model))
    builder.ExportInput(diff_ik.GetInputPort("twist"), "twist")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(camera.GetOutputPort("pose"), "pose")
    builder.ExportOutput(diff_ik.GetOutputPort("status"), "status")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_state_output_port(robot.model), "state")
    diagram = builder.Build()
    diagram.set_name("arm")
    X_WB = base_body(plant, robot.model).EvalPoseInWorld(plant.CreateDefaultContext())
    names, nq = joint_names(plant, robot.model), plant.num_positions(robot.model)

    def record(rows: dict, status: int) -> ArmRecord:
        achieved = achieved_twists(control_plant, control_robot.camera, rows["state"])
        return ArmRecord(
            q=rows["state"][:, :nq].copy(),
            omega_achieved=achieved[:, :3],
            v_achieved=achieved[:, 3:],
            robot_status=status,
            joint_names=np.array(names),
            base_position=X_WB.translation().copy(),
            base_rotation=X_WB.rotation().matrix().copy(),
        )

    mount = None
    if scenario.camera.measurement == "rendered":
        mount = (plant.GetBodyFrameIdOrThrow(robot.camera.body().index()), robot.camera.GetFixedPoseInBodyFrame())
    return Carrier(
        diagram,
        logged=("state",),
        record=record,
        X_UW=upright(scenario.robot.gravity),
        camera_mount=mount,
    )
