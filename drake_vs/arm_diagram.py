"""The eye-in-hand arm: a MultibodyPlant PA10-like arm carrying the servo's camera.

The plant's world frame W is the desired camera frame. Its joints are PD-controlled
actuators (SAP) with gravity compensated by inverse dynamics; the servo's camera
twist goes through Drake's differential IK to the commanded joint positions, and the
camera pose fed to the projection is the one measured from the plant's state.
"""

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder

from drake_vs.arm import CAMERA_FRAME, add_pa10
from drake_vs.arm_systems import ArmCamera, CameraTwistToJoints
from drake_vs.scenario import Scenario, ScenarioError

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
        plant, scene_graph = MultibodyPlant(robot.time_step), None
    else:
        config = MultibodyPlantConfig(time_step=robot.time_step, discrete_contact_approximation="sap")
        plant, scene_graph = AddMultibodyPlant(config, builder)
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


def add_arm(builder: DiagramBuilder, scenario: Scenario):
    """Adds the plant, its PD and gravity-compensation control and the differential IK.

    Returns (plant, scene_graph, model, camera, diff_ik): `camera` outputs the measured
    ``X_WC`` and achieved ``twist``; `diff_ik` takes the commanded ``twist``.
    """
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
        CameraTwistToJoints(control_plant, control_plant.GetFrameByName(CAMERA_FRAME), q0, scenario.controller.period),
    )
    builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(model))
    return plant, scene_graph, model, camera, diff_ik
