"""The eye-in-hand arm carrier: a robot from the scenario's description carrying the camera.

The plant's world frame W is the desired camera frame. The robot's joints are
PD-controlled actuators with gravity compensated by inverse dynamics; the servo's camera
twist goes through Drake's differential IK to the commanded joint positions, and the
camera pose it outputs is the one measured from the plant's state. Any number of joints.
"""

import copy
import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JointActuatorIndex, PdControllerGains
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder

from drake_vs.carriers import Carrier, upright
from drake_vs.carriers.arm_systems import (
    ArmCamera,
    CameraTwistToJoints,
    body_origins,
    camera_jacobian,
    half_ranges,
    joint_middle,
    limit_distances,
    manipulabilities,
    manipulability,
    reach,
    wrapped_near,
)
from drake_vs.carriers.renderer import add_renderer
from drake_vs.carriers.rendering import markers
from drake_vs.carriers.robot import Robot, add_robot, base_body, check_robot, drake_message, joint_names
from drake_vs.core.preview import servo_path
from drake_vs.results.trajectory import ArmRecord
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.quantities import hand_eye_transform, initial_pose, target_points, true_intrinsics
from drake_vs.scenario.schema import HandEyeErrorConfig, Scenario
from drake_vs.scenario.spec import servo_spec

IK_ATTEMPTS = 30
# A start, and the joint path from it to the goal, nearer a singularity than this
# manipulability (arm_systems.manipulability) are set aside when another is not: the
# arm slows down below arm_systems.SLOW_MANIPULABILITY.
MIN_START_MANIPULABILITY = 0.1
MIN_LIMIT_DISTANCE = 0.1  # rad: the least room from a joint limit a start and its way keep, when one can
PATH_SAMPLES = 40  # camera poses checked along the way from a start to the goal
PATH_CANDIDATES = 6  # starts followed along it at most


def make_arm_plant(scenario: Scenario, builder: DiagramBuilder = None):
    """The robot (and, in a diagram, the target's markers, and a renderer for a rendered
    camera) in a finalized plant.

    With a builder: (plant, scene_graph, robot) added to it, the robot's camera its true
    mount (robot.hand_eye_error); without: a standalone control plant (plant, None,
    robot), the scene without the target and the camera as modelled, for inverse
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
        # The servo reads the arm's state at each tick, and the camera's motion between
        # ticks from it: the plant's outputs report its current state, not one sampled a
        # step before (Drake's default).
        plant_config = copy.copy(config.plant)
        plant_config.use_sampled_output_ports = False
        plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    robot = add_robot(plant, config)
    if builder is not None and config.hand_eye_error is not None:
        robot = dataclasses.replace(robot, camera=_true_camera(plant, robot, config.hand_eye_error))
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


def _true_camera(plant: MultibodyPlant, robot: Robot, error: HandEyeErrorConfig):
    """The camera's true frame: the model's camera frame C moved by the hand-eye error
    (X_CT, in C), on the same body."""
    return plant.AddFrame(FixedOffsetFrame("hand_eye_true_camera", robot.camera, hand_eye_transform(error)))


def initial_joints(scenario: Scenario, plant: MultibodyPlant, robot: Robot) -> tuple[np.ndarray, float]:
    """(q, room along): the robot's initial configuration q [rad], robot.initial_joints
    (which must place the camera at initial_camera, within 1 mm and 1 mrad) or the
    joint-limited IK solution placing it there that leaves the most room on the way to
    the goal (start_room); and the arm's least room along that way from q (path_room: 0
    where the arm cannot follow it). `plant` is the control plant."""
    X_WC = initial_pose(scenario)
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
        return q, path_room(plant, robot, q, preview_path(scenario))
    starts = ik_solutions(plant, robot, X_WC, scenario.simulation.seed)
    if not starts:
        raise ScenarioError("the robot cannot reach initial_camera (inverse kinematics found no solution)")
    distinct = {tuple(np.round(wrapped_near(plant, q), 3)): wrapped_near(plant, q) for q in starts}
    return start_room(plant, robot, list(distinct.values()), preview_path(scenario))


REACH_ATTEMPTS = 5  # seeded random guesses before a pose is taken to be out of the robot's reach


def reaches_with_room(plant: MultibodyPlant, robot: Robot, X_WC: RigidTransform, seed: int) -> bool:
    """Whether the robot (in a control plant) places its camera at X_WC with room: by a
    joint-limited IK solution (from REACH_ATTEMPTS seeded random guesses) that, turned to
    the middle of its ranges, has the room start_room asks of a start."""
    solutions, scale = _ik_tries(plant, robot, X_WC, seed, REACH_ATTEMPTS), reach(plant, robot.camera)
    context = plant.CreateDefaultContext()
    return any(_room(plant, robot, context, wrapped_near(plant, q), scale) >= 1.0 for q in solutions)


def _room(plant: MultibodyPlant, robot: Robot, context, q: np.ndarray, scale: float) -> float:
    """The room of the arm at q, as a fraction of the least a start keeps: the smaller of
    its manipulability over MIN_START_MANIPULABILITY and its joints' distance to their
    limits over MIN_LIMIT_DISTANCE (1 or more: enough). `scale`: the arm's reach [m];
    `context`, the plant's, is left at q."""
    plant.SetPositions(context, q)
    room = manipulability(camera_jacobian(plant, context, robot.camera), scale)
    return min(room / MIN_START_MANIPULABILITY, limit_distances(plant, q[None])[0] / MIN_LIMIT_DISTANCE)


def preview_path(scenario: Scenario) -> np.ndarray:
    """PATH_SAMPLES camera poses ([R_WC | p_WC], (k, 3, 4)) along the way the servo takes
    the camera from initial_camera to the goal with an ideal camera (core.preview)."""
    s = scenario
    ticks = round(s.simulation.duration / s.controller.period) + 1
    size = (s.camera.width, s.camera.height)
    path = servo_path(servo_spec(s), target_points(s), true_intrinsics(s), size, initial_pose(s).GetAsMatrix34(), ticks)
    return path[np.unique(np.linspace(0, len(path) - 1, PATH_SAMPLES).round().astype(int))]


def _solve_ik(plant: MultibodyPlant, robot: Robot, X_WC: RigidTransform, guess, centre) -> np.ndarray | None:
    """The joint-limited configuration placing the camera at X_WC nearest `centre` (each
    joint weighted by its half range), from the initial guess; None if IK finds none."""
    ik = InverseKinematics(plant)
    p_WC = X_WC.translation()
    ik.AddPositionConstraint(robot.camera, np.zeros(3), plant.world_frame(), p_WC, p_WC)
    ik.AddOrientationConstraint(plant.world_frame(), X_WC.rotation(), robot.camera, RigidTransform().rotation(), 1e-6)
    ik.prog().AddQuadraticErrorCost(np.diag(half_ranges(plant) ** -2.0), centre, ik.q())
    ik.prog().SetInitialGuess(ik.q(), guess)
    result = Solve(ik.prog())
    return result.GetSolution(ik.q()) if result.is_success() else None


def ik_solutions(plant: MultibodyPlant, robot: Robot, X_WC: RigidTransform, seed: int) -> list:
    """The joint-limited IK solutions placing the camera at X_WC, from IK_ATTEMPTS seeded
    random guesses, each drawn toward the middle of the joint ranges (the ways to reach
    a pose are a continuum for a redundant robot, a few branches for a 6-DOF one)."""
    return list(_ik_tries(plant, robot, X_WC, seed, IK_ATTEMPTS))


def _ik_tries(plant: MultibodyPlant, robot: Robot, X_WC: RigidTransform, seed: int, attempts: int):
    """The IK solutions of `attempts` seeded random guesses, one by one as they are found."""
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    rng = np.random.default_rng(seed)
    # Guesses inside the limits; a joint without limits starts within a turn.
    low = np.where(np.isfinite(lower), 0.8 * lower, -np.pi)
    high = np.where(np.isfinite(upper), 0.8 * upper, np.pi)
    for _ in range(attempts):
        q = _solve_ik(plant, robot, X_WC, rng.uniform(low, high), joint_middle(plant))
        if q is not None:
            yield q


def path_room(plant: MultibodyPlant, robot: Robot, q_start: np.ndarray, path: np.ndarray) -> float:
    """The least room (_room) of the arm from q_start, which places the camera at the first
    of the camera poses `path` ([R_WC | p_WC], (k, 3, 4)), following them (each pose's IK
    nearest the last configuration). 0 where it cannot follow, or where a 6-DOF arm's
    Jacobian determinant changes sign along them (it went through a singularity)."""
    q, rooms, sides = q_start, [], set()
    context, scale = plant.CreateDefaultContext(), reach(plant, robot.camera)
    for k, X in enumerate(path):
        q = q if k == 0 else _solve_ik(plant, robot, RigidTransform(X), q, q)
        if q is None:
            return 0.0
        rooms.append(_room(plant, robot, context, q, scale))
        if plant.num_velocities() == 6:  # the context is at q
            sides.add(np.sign(np.linalg.det(camera_jacobian(plant, context, robot.camera))))
    return 0.0 if len(sides) > 1 else min(rooms)


def start_room(plant: MultibodyPlant, robot: Robot, starts: list, path: np.ndarray) -> tuple[np.ndarray, float]:
    """(q, its least room along the path): of the joint configurations `starts` that place
    the camera at the first of the camera poses `path` (its way to the goal), the one
    that leaves the most room. Those with room at the start (_room), nearest the middle
    of the joint ranges first (each joint weighted by its half range), the
    PATH_CANDIDATES first of them are followed along the path (path_room): the first
    that keeps that room all along, else the one whose least room along it is the most.
    Without a start with room, the nearest the middle."""
    middle, half_range = joint_middle(plant), half_ranges(plant)
    by_middle = sorted(starts, key=lambda q: float(np.sum(((q - middle) / half_range) ** 2)))
    context, scale = plant.CreateDefaultContext(), reach(plant, robot.camera)
    at_start = [q for q in by_middle if _room(plant, robot, context, q, scale) >= 1.0][:PATH_CANDIDATES]
    if not at_start:
        return by_middle[0], path_room(plant, robot, by_middle[0], path)
    best, best_room = at_start[0], -1.0
    for q in at_start:
        along = path_room(plant, robot, q, path)
        if along >= 1.0:
            return q, along
        if along > best_room:
            best, best_room = q, along
    return best, best_room


def arm_carrier(scenario: Scenario, *, period: float) -> Carrier:
    """The arm carrier (see drake_vs.carriers): the plant, its PD and gravity-compensation
    control, and the differential IK from the commanded twist held for `period` [s]. Logs
    the robot's ``state`` [q; v] and the camera's ``achieved_twist``, from which its
    ArmRecord has the joints, their room and the camera's motion."""
    builder = DiagramBuilder()
    plant, scene_graph, robot = make_arm_plant(scenario, builder)
    control_plant, _, control_robot = make_arm_plant(scenario)
    q0, room_along = initial_joints(scenario, control_plant, control_robot)
    plant.SetDefaultPositions(robot.model, q0)
    gravity = builder.AddNamedSystem(
        "gravity_compensation",
        InverseDynamics(control_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
    )
    builder.Connect(plant.get_state_output_port(robot.model), gravity.get_input_port_estimated_state())
    builder.Connect(gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(robot.model))
    camera = builder.AddNamedSystem("arm_camera", ArmCamera(plant, robot.camera))
    builder.Connect(plant.get_body_poses_output_port(), camera.GetInputPort("body_poses"))
    # The model's camera frame C in the true one T (the hand-eye error's inverse), both on one body B.
    X_TC = robot.camera.GetFixedPoseInBodyFrame().InvertAndCompose(control_robot.camera.GetFixedPoseInBodyFrame())
    diff_ik = builder.AddNamedSystem(
        "diff_ik", CameraTwistToJoints(control_plant, control_robot.camera, q0, period, X_TC)
    )
    builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(robot.model))
    builder.Connect(camera.GetOutputPort("pose"), diff_ik.GetInputPort("camera_pose"))
    builder.ExportInput(diff_ik.GetInputPort("twist"), "twist")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(camera.GetOutputPort("pose"), "pose")
    builder.ExportOutput(diff_ik.GetOutputPort("status"), "status")
    builder.ExportOutput(diff_ik.GetOutputPort("achieved_twist"), "achieved_twist")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_state_output_port(robot.model), "state")
    diagram = builder.Build()
    diagram.set_name("arm")
    X_WB = base_body(plant, robot.model).EvalPoseInWorld(plant.CreateDefaultContext())
    names, nq = joint_names(plant, robot.model), plant.num_positions(robot.model)

    def record(rows: dict, status: int) -> ArmRecord:
        q = rows["state"][:, :nq].copy()
        return ArmRecord(
            q=q,
            omega_achieved=rows["achieved_twist"][:, :3].copy(),
            v_achieved=rows["achieved_twist"][:, 3:].copy(),
            manipulability=manipulabilities(control_plant, control_robot.camera, q),
            link_positions=body_origins(control_plant, control_robot.model, q[[0, -1]])
            if len(q)
            else np.zeros((0, 0, 3)),
            limit_distance=limit_distances(control_plant, q),
            path_room=room_along,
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
        logged=("state", "achieved_twist"),
        record=record,
        X_UW=upright(scenario.robot.gravity),
        camera_mount=mount,
    )
