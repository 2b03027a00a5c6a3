"""Builds the free-flying-camera servo Diagram from a scenario and simulates it."""

import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from drake_vs.camera import project
from drake_vs.scenario import Scenario
from drake_vs.systems import CameraProjection, FreeFlyingCamera, PoseEstimator, PoseToVector, ServoController


def add_servo(builder: DiagramBuilder, scenario: Scenario):
    """Adds projection, estimation and control for a scenario; returns the three systems.

    The caller connects a camera pose source to projection's ``X_WC`` input and the
    controller's ``twist`` output to whatever moves the camera.
    """
    s = scenario
    projection = builder.AddNamedSystem(
        "projection",
        CameraProjection(s.points(), s.K(), s.camera.width, s.camera.height, s.camera.pixel_noise, s.simulation.seed),
    )
    estimator = builder.AddNamedSystem(
        "pose_estimator",
        PoseEstimator(s.desired_pixels(), s.K_hat(), squared_error=s.controller.image_error == "mean_squared_norm"),
    )
    controller = builder.AddNamedSystem("controller", ServoController(s.control_law(), s.controller.period))
    for name in ("image_points", "visible"):
        builder.Connect(projection.GetOutputPort(name), estimator.GetInputPort(name))
        builder.Connect(projection.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("r", "t_dir", "image_error", "status"):
        builder.Connect(estimator.GetOutputPort(name), controller.GetInputPort(name))
    return projection, estimator, controller


@dataclass
class ServoDiagram:
    """The built Diagram and the loggers that record one row per control tick."""

    diagram: Diagram
    pose_log: object
    twist_log: object
    mode_log: object


def build_free_flying(scenario: Scenario) -> ServoDiagram:
    """The paper's simulated setting: a free-flying camera driven by the servo's twist."""
    builder = DiagramBuilder()
    period = scenario.controller.period
    camera = builder.AddNamedSystem("camera", FreeFlyingCamera(scenario.X_WC_initial(), period))
    projection, _, controller = add_servo(builder, scenario)
    builder.Connect(camera.GetOutputPort("X_WC"), projection.GetInputPort("X_WC"))
    builder.Connect(controller.GetOutputPort("twist"), camera.GetInputPort("twist"))
    pose = builder.AddNamedSystem("camera_pose", PoseToVector())
    builder.Connect(camera.GetOutputPort("X_WC"), pose.get_input_port())
    logs = [
        LogVectorOutput(port, builder, period)
        for port in (pose.get_output_port(), controller.GetOutputPort("twist"), controller.GetOutputPort("mode"))
    ]
    for log, name in zip(logs, ("pose_log", "twist_log", "mode_log"), strict=True):
        log.set_name(name)
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(controller.GetOutputPort("twist"), "twist")
    builder.ExportOutput(controller.GetOutputPort("mode"), "mode")
    diagram = builder.Build()
    diagram.set_name("drake_vs_free_flying")
    return ServoDiagram(diagram, *logs)


@dataclass
class Trajectory:
    """One row per control tick; see README for the units and frames."""

    time: np.ndarray  # (N,) [s]
    camera_position: np.ndarray  # (N, 3) p_WC [m]
    camera_rotation: np.ndarray  # (N, 3, 3) R_WC
    image_points: np.ndarray  # (N, n, 2) true projections [px]
    depth: np.ndarray  # (N, n) [m]
    state: np.ndarray  # (N,) Mode
    omega: np.ndarray  # (N, 3) commanded [rad/s], frame C
    v: np.ndarray  # (N, 3) commanded [m/s], frame C
    wall_time: float  # [s] spent simulating


def simulate(scenario: Scenario, should_stop=None) -> Trajectory:
    """Runs the free-flying diagram for the scenario's duration, or until should_stop()
    returns True (checked at every simulator step)."""
    servo = build_free_flying(scenario)
    simulator = Simulator(servo.diagram)
    if should_stop is not None:
        simulator.set_monitor(
            lambda _: (
                EventStatus.ReachedTermination(None, "stop requested") if should_stop() else EventStatus.DidNothing()
            )
        )
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.simulation.duration)
    wall_time = time.perf_counter() - start
    context = simulator.get_context()
    # The loggers publish at each tick before that tick's discrete update: row k holds
    # the pose at t_k and the twist and mode commanded at t_(k-1). Re-align so that
    # row k pairs the pose at t_k with the command computed from it.
    pose, twist, mode = (log.FindLog(context).data().T for log in (servo.pose_log, servo.twist_log, servo.mode_log))
    times = servo.pose_log.FindLog(context).sample_times()[:-1]
    pose, twist, mode = pose[:-1], twist[1:], mode[1:]
    rotations = pose[:, 3:].reshape(-1, 3, 3)
    p_WP, K = scenario.points(), scenario.K()
    views = [
        project(p_WP, RigidTransform(RotationMatrix(R), p), K) for R, p in zip(rotations, pose[:, :3], strict=True)
    ]
    return Trajectory(
        time=times,
        camera_position=pose[:, :3].copy(),
        camera_rotation=rotations,
        image_points=np.array([pixels for pixels, _ in views]),
        depth=np.array([depths for _, depths in views]),
        state=mode[:, 0].astype(int),
        omega=twist[:, :3].copy(),
        v=twist[:, 3:].copy(),
        wall_time=wall_time,
    )
