"""Builds the servo Diagram from a scenario (free-flying camera or arm) and simulates it."""

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from drake_vs.arm_diagram import add_arm
from drake_vs.camera import project
from drake_vs.meshcat_view import UPRIGHT, ServoView
from drake_vs.scenario import Scenario
from drake_vs.servo import Estimate
from drake_vs.switching import Mode
from drake_vs.systems import CameraProjection, FreeFlyingCamera, PoseEstimator, PoseToVector, ServoController


def add_servo(builder: DiagramBuilder, scenario: Scenario):
    """Adds projection, estimation and control for a scenario; returns the three systems.

    The caller connects a camera pose source to projection's ``X_WC`` input and the
    controller's ``twist`` output to whatever moves the camera.
    """
    s = scenario
    spec = s.servo_spec()
    projection = builder.AddNamedSystem(
        "projection",
        CameraProjection(
            s.points(),
            s.K(),
            s.camera.width,
            s.camera.height,
            s.camera.pixel_noise,
            s.simulation.seed,
            [(o.start, o.end, o.points) for o in s.camera.occlusions],
        ),
    )
    estimator = builder.AddNamedSystem("pose_estimator", PoseEstimator(spec))
    controller = builder.AddNamedSystem("controller", ServoController(spec))
    for name in ("image_points", "visible"):
        builder.Connect(projection.GetOutputPort(name), estimator.GetInputPort(name))
        builder.Connect(projection.GetOutputPort(name), controller.GetInputPort(name))
    builder.Connect(estimator.GetOutputPort("estimate"), controller.GetInputPort("estimate"))
    builder.Connect(controller.GetOutputPort("twist"), estimator.GetInputPort("twist"))
    return projection, estimator, controller


@dataclass
class ServoDiagram:
    """The built Diagram, its loggers (one row per control tick) by name, and the arm's
    systems when there is one."""

    diagram: Diagram
    logs: dict
    diff_ik: object = None
    plant: object = None
    scene_graph: object = None


def build_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> ServoDiagram:
    """The servo around a free-flying camera (the paper's simulations), or around the
    camera on the arm's flange when the scenario has a robot section; drawn in meshcat
    when one is given."""
    builder = DiagramBuilder()
    period = scenario.controller.period
    projection, _, controller = add_servo(builder, scenario)
    logged = {name: controller.GetOutputPort(name) for name in ("twist", "mode", "estimate")}
    arm = {}
    if scenario.robot is None:
        camera = builder.AddNamedSystem("camera", FreeFlyingCamera(scenario.X_WC_initial(), period))
        builder.Connect(controller.GetOutputPort("twist"), camera.GetInputPort("twist"))
        name = "drake_vs_free_flying"
    else:
        plant, scene_graph, model, camera, diff_ik = add_arm(builder, scenario)
        builder.Connect(controller.GetOutputPort("twist"), diff_ik.GetInputPort("twist"))
        logged.update(
            state=plant.get_state_output_port(model),
            achieved_twist=camera.GetOutputPort("twist"),
        )
        arm = dict(diff_ik=diff_ik, plant=plant, scene_graph=scene_graph)
        name = "drake_vs_arm"
    builder.Connect(camera.GetOutputPort("X_WC"), projection.GetInputPort("X_WC"))
    pose = builder.AddNamedSystem("camera_pose", PoseToVector())
    builder.Connect(camera.GetOutputPort("X_WC"), pose.get_input_port())
    logged["pose"] = pose.get_output_port()
    if meshcat is not None:
        _add_view(builder, scenario, meshcat, camera, projection, arm.get("scene_graph"))
    logs = {}
    for key, port in logged.items():
        logs[key] = LogVectorOutput(port, builder, period)
        logs[key].set_name(f"{key}_log")
    builder.ExportOutput(camera.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(controller.GetOutputPort("twist"), "twist")
    builder.ExportOutput(controller.GetOutputPort("mode"), "mode")
    diagram = builder.Build()
    diagram.set_name(name)
    return ServoDiagram(diagram, logs, **arm)


def _add_view(builder, scenario: Scenario, meshcat: Meshcat, camera, projection, scene_graph) -> None:
    """Meshcat: the arm and target (when there is a scene graph), the camera's frustum and
    image, and its trail, shown upright (the arm's base frame, or the desired camera's
    image-up as +z)."""
    if scene_graph is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
        X_UW = scenario.X_WB().inverse()
    else:
        X_UW = RigidTransform(UPRIGHT)
    meshcat.SetTransform("/drake", X_UW)
    # Look at the target and both camera poses from the side, a few scene sizes away.
    p_W = np.vstack((scenario.points(), scenario.X_WC_initial().translation(), np.zeros(3)))
    center = p_W.mean(axis=0)
    size = np.linalg.norm(p_W - center, axis=1).max()
    meshcat.SetCameraPose(X_UW @ (center + size * np.array([-2.0, -1.0, -1.0])), X_UW @ center)
    image_depth = 0.5 * float(scenario.points()[:, 2].min())
    view = builder.AddNamedSystem("servo_view", ServoView(meshcat, scenario, image_depth, scene_graph is None))
    builder.Connect(camera.GetOutputPort("X_WC"), view.GetInputPort("X_WC"))
    for name in ("image_points", "visible"):
        builder.Connect(projection.GetOutputPort(name), view.GetInputPort(name))


def _settled(diagram, scenario: Scenario, context, should_stop):
    """A stop condition: should_stop(), or the mode CONVERGED, or HOLD with no occlusion
    to come, for the scenario's settle time (and two ticks more, so that the logged
    ticks cover it)."""
    mode_port = diagram.GetOutputPort("mode")
    last_occlusion = max((o.end for o in scenario.camera.occlusions), default=0.0)
    window = scenario.controller.settle_time + 2.0 * scenario.controller.period
    since = [None]

    def stop():
        t = context.get_time()
        if mode_port.Eval(context)[0] in (Mode.CONVERGED, Mode.HOLD) and t >= last_occlusion:
            since[0] = t if since[0] is None else since[0]
        else:
            since[0] = None
        return should_stop() or (since[0] is not None and t - since[0] >= window)

    return stop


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
    image_error: np.ndarray  # (N,) measured, eq. (2) [normalised units]
    estimate_status: np.ndarray  # (N,) EstimateStatus
    estimate_residual: np.ndarray  # (N,) RMS residual of the chosen model [px]
    r_estimate: np.ndarray  # (N, 3) estimated axis-angle of R_CW [rad]
    t_dir_estimate: np.ndarray  # (N, 3) estimated direction of p_CW, frame C (zero without translation)
    parallax: np.ndarray  # (N,) estimated mean parallax [rad]
    wall_time: float  # [s] spent simulating
    arm: dict = field(default_factory=dict)  # arm runs only: q, achieved twist, robot status, base pose


def simulate(
    scenario: Scenario, should_stop=None, meshcat: Meshcat | None = None, realtime_rate=0.0, until_settled=False
) -> Trajectory:
    """Runs the scenario's diagram for its duration, or until should_stop() returns True
    or the arm stops (both checked at every simulator step). With a meshcat, the run is
    drawn there, paced at realtime_rate times real time (0: as fast as possible).
    until_settled: the run also ends once the servo has been converged, or holding with
    no occlusion to come, for the scenario's controller.settle_time."""
    servo = build_diagram(scenario, meshcat)
    simulator = Simulator(servo.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    stop = should_stop or (lambda: False)
    if until_settled:
        stop = _settled(servo.diagram, scenario, simulator.get_context(), stop)
    if servo.diff_ik is not None:
        status_port = servo.diff_ik.GetOutputPort("status")
        diff_ik_context = servo.diff_ik.GetMyContextFromRoot(simulator.get_context())

        def stop(should_stop=stop):
            return should_stop() or status_port.Eval(diff_ik_context)[0] != 0

    simulator.set_monitor(
        lambda _: EventStatus.ReachedTermination(None, "stopped") if stop() else EventStatus.DidNothing()
    )
    start = time.perf_counter()
    simulator.AdvanceTo(scenario.simulation.duration)
    wall_time = time.perf_counter() - start
    context = simulator.get_context()
    # The loggers publish at each tick before that tick's discrete update: row k holds
    # the measurements at t_k and the twist and mode commanded at t_(k-1). Re-align so
    # that row k pairs the measurements at t_k with the command computed from them.
    data = {key: log.FindLog(context).data().T for key, log in servo.logs.items()}
    data = {key: rows[1:] if key in ("twist", "mode", "estimate") else rows[:-1] for key, rows in data.items()}
    times = servo.logs["pose"].FindLog(context).sample_times()[:-1]
    pose = data["pose"]
    rotations = pose[:, 3:].reshape(-1, 3, 3)
    p_WP, K = scenario.points(), scenario.K()
    views = [
        project(p_WP, RigidTransform(RotationMatrix(R), p), K) for R, p in zip(rotations, pose[:, :3], strict=True)
    ]
    arm = {}
    if scenario.robot is not None:
        X_WB = scenario.X_WB()
        arm = {
            "q": data["state"][:, :6].copy(),
            "omega_achieved": data["achieved_twist"][:, :3].copy(),
            "v_achieved": data["achieved_twist"][:, 3:].copy(),
            "robot_status": int(status_port.Eval(diff_ik_context)[0]),  # at the end of the run
            "base_position": X_WB.translation().copy(),
            "base_rotation": X_WB.rotation().matrix().copy(),
        }
    return Trajectory(
        time=times,
        camera_position=pose[:, :3].copy(),
        camera_rotation=rotations,
        image_points=np.array([pixels for pixels, _ in views]),
        depth=np.array([depths for _, depths in views]),
        state=data["mode"][:, 0].astype(int),
        omega=data["twist"][:, :3].copy(),
        v=data["twist"][:, 3:].copy(),
        **Estimate.unpack(data["estimate"]),
        wall_time=wall_time,
        arm=arm,
    )
