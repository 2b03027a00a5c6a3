"""Builds the servo Diagram from a scenario, around its carrier, and simulates it."""

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, Selector, SelectorParams, VectorLogSink

from drake_vs.carriers import Carrier, build_carrier
from drake_vs.carriers.robot import drake_message
from drake_vs.core.camera import STAMP, project_poses
from drake_vs.core.servo import Command, ServoSpec
from drake_vs.core.switching import Mode
from drake_vs.results.trajectory import CarrierStatus, Trajectory
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.quantities import initial_pose, target_points, true_intrinsics
from drake_vs.scenario.schema import Scenario
from drake_vs.scenario.spec import servo_spec
from drake_vs.systems.camera_chain import add_camera_chain
from drake_vs.systems.meshcat_view import ServoView
from drake_vs.systems.rendered_camera import FrameKeeper, add_rendered_camera
from drake_vs.systems.servo_systems import CameraProjection, PoseEstimator, ServoController

FRAMES_KEPT = 6  # images a rendered camera keeps of a run, for figures/camera_frames.png


def add_servo(builder: DiagramBuilder, spec: ServoSpec, measurement: OutputPort, carrier):
    """Adds estimation and control, fed by a ``measurement`` port (3n + camera.STAMP, or 3n
    detections from a camera without a chain: exposed and arriving at each tick) and the
    `carrier` system's ``achieved_twist`` and ``status``, and a Selector of the parts of
    the controller's command. Returns the ports of the logged part of the ``command``
    (servo.Command.logged: twist, mode, estimate), its ``twist`` (6) and its ``mode`` (1);
    the caller connects the twist to whatever moves the camera."""
    stamped = measurement.size() == 3 * spec.n + STAMP
    estimator = builder.AddNamedSystem("pose_estimator", PoseEstimator(spec, stamped))
    controller = builder.AddNamedSystem("controller", ServoController(spec))
    parts = builder.AddNamedSystem("command_parts", Selector(_command_parts(spec)))
    command = controller.GetOutputPort("command")
    achieved = carrier.GetOutputPort("achieved_twist")
    builder.Connect(achieved, estimator.GetInputPort("achieved_twist"))
    builder.Connect(achieved, controller.GetInputPort("achieved_twist"))
    builder.Connect(carrier.GetOutputPort("status"), controller.GetInputPort("carrier_status"))
    builder.Connect(measurement, estimator.GetInputPort("measurement"))
    builder.Connect(estimator.GetOutputPort("estimate"), controller.GetInputPort("estimate"))
    builder.Connect(command, estimator.GetInputPort("prior"))
    builder.Connect(command, parts.get_input_port())
    return parts.GetOutputPort("logged"), parts.GetOutputPort("twist"), parts.GetOutputPort("mode")


def _command_parts(spec: ServoSpec) -> SelectorParams:
    """The twist, the mode and the logged part of a command, as a Selector's outputs: they
    depend on the command alone (a Demultiplexer's outputs depend on the time too, which
    would make the arm's differential IK, cached on its twist input, solve again at every
    plant step)."""

    def output(name, offsets):
        picks = [SelectorParams.OutputSelection(input_port_index=0, input_offset=i) for i in offsets]
        return SelectorParams.OutputPortParams(name=name, selections=picks)

    return SelectorParams(
        inputs=[SelectorParams.InputPortParams(name="command", size=Command.size(spec.n, spec.history))],
        outputs=[
            output("twist", range(Command.TWIST, Command.TWIST + 6)),
            output("mode", [Command.MODE]),
            output("logged", range(Command.logged(spec.n))),
        ],
    )


def add_camera(builder: DiagramBuilder, scenario: Scenario, carrier: Carrier, body, period: float):
    """The camera on the carrier (added to builder as `body`) and its chain to the
    controller: the analytic projection of the points from its ``pose``, or, for
    camera.measurement rendered, the images rendered at its camera mount and the markers
    found in them; then the chain's lost frames, wrong matches and latency
    (systems.camera_chain). Returns the ``measurement`` port (3n + camera.STAMP; 3n
    without a chain), the chain's ``faults`` port (None without a chain) and, for a
    rendered camera, the FrameKeeper of a few images (FRAMES_KEPT, spread over the run),
    else None."""
    s = scenario
    keeper = None
    if s.camera.measurement == "rendered":
        keep_times = np.linspace(0.0, s.simulation.duration, FRAMES_KEPT)
        query_object = body.GetOutputPort("query_object")
        detections, keeper = add_rendered_camera(builder, s, carrier.camera_mount, query_object, keep_times, period)
    else:
        occlusions = [(o.start, o.end, o.points) for o in s.camera.occlusions]
        projection = CameraProjection(
            target_points(s),
            true_intrinsics(s),
            s.camera.width,
            s.camera.height,
            s.camera.pixel_noise,
            s.simulation.seed,
            occlusions,
        )
        projection = builder.AddNamedSystem("projection", projection)
        builder.Connect(body.GetOutputPort("pose"), projection.GetInputPort("pose"))
        detections = projection.GetOutputPort("detections")
    measurement, faults = add_camera_chain(builder, detections, s, period)
    return measurement, faults, keeper


@dataclass
class ServoDiagram:
    """The built Diagram, its logger and its carrier. The logger holds one row per control
    tick, the logged ports side by side: `columns` names the rows' slice of each. The
    Diagram exports ``X_WC``, ``twist``, ``mode`` and ``carrier_status``."""

    diagram: Diagram
    log: VectorLogSink
    columns: dict[str, slice]
    carrier: Carrier
    spec: ServoSpec
    frame_keeper: FrameKeeper | None  # a rendered camera's kept images


def build_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> ServoDiagram:
    """The servo around the scenario's carrier (drake_vs.carriers), drawn in meshcat when
    one is given."""
    builder = DiagramBuilder()
    spec = servo_spec(scenario)
    carrier = build_carrier(scenario, period=spec.period)
    name = f"drake_vs_{carrier.diagram.get_name()}"
    body = builder.AddNamedSystem("carrier", carrier.diagram)
    measurement, faults, keeper = add_camera(builder, scenario, carrier, body, spec.period)
    command, twist, mode = add_servo(builder, spec, measurement, body)
    builder.Connect(twist, body.GetInputPort("twist"))
    logged = {"command": command, "pose": body.GetOutputPort("pose"), "status": body.GetOutputPort("status")}
    if faults is not None:
        logged["faults"] = faults
    logged.update({name: body.GetOutputPort(name) for name in carrier.logged})
    if meshcat is not None:
        _add_view(builder, scenario, meshcat, carrier, body, measurement, spec.period)
    # One logger of the logged ports side by side: a periodic event costs as much as the
    # copy it makes.
    sizes = [port.size() for port in logged.values()]
    row = builder.AddNamedSystem("logged_row", Multiplexer(sizes))
    for i, port in enumerate(logged.values()):
        builder.Connect(port, row.get_input_port(i))
    log = LogVectorOutput(row.get_output_port(), builder, spec.period)
    log.set_name("log")
    ends = np.cumsum(sizes)
    columns = {key: slice(end - size, end) for key, size, end in zip(logged, sizes, ends, strict=True)}
    builder.ExportOutput(body.GetOutputPort("X_WC"), "X_WC")
    builder.ExportOutput(body.GetOutputPort("status"), "carrier_status")
    builder.ExportOutput(twist, "twist")
    builder.ExportOutput(mode, "mode")
    diagram = builder.Build()
    diagram.set_name(name)
    return ServoDiagram(diagram, log, columns, carrier, spec, keeper)


def _add_view(builder, scenario: Scenario, meshcat: Meshcat, carrier: Carrier, body, measurement, period) -> None:
    """Meshcat: the carrier's geometry (when it has a scene graph) or the target, the
    camera's frustum and image with the measured points, and its trail, shown upright
    (carrier.X_UW)."""
    has_geometry = body.HasOutputPort("query_object")
    if has_geometry:
        MeshcatVisualizer.AddToBuilder(builder, body.GetOutputPort("query_object"), meshcat)
    X_UW = carrier.X_UW
    meshcat.SetTransform("/drake", X_UW)
    # Look at the target and both camera poses from the side, a few scene sizes away.
    p_W = np.vstack((target_points(scenario), initial_pose(scenario).translation(), np.zeros(3)))
    center = p_W.mean(axis=0)
    size = np.linalg.norm(p_W - center, axis=1).max()
    meshcat.SetCameraPose(X_UW @ (center + size * np.array([-2.0, -1.0, -1.0])), X_UW @ center)
    image_depth = 0.5 * float(target_points(scenario)[:, 2].min())
    view = ServoView(meshcat, scenario, image_depth, not has_geometry, period, measurement.size())
    view = builder.AddNamedSystem("servo_view", view)
    builder.Connect(body.GetOutputPort("X_WC"), view.GetInputPort("X_WC"))
    builder.Connect(measurement, view.GetInputPort("measurement"))


def _end_of_run(servo: ServoDiagram, scenario: Scenario, until_settled: bool):
    """end_row(context): the first logged row (one a tick, at the tick's publish time) at
    which the run ends, once it has, else None: the row after the carrier's status is
    first not OK (that row's command, HOLD, is the last of the run); or, until
    settled, the mode CONVERGED, or HOLD with no occlusion to come, for the scenario's
    settle time and two ticks more (so that the logged ticks cover it). Each call looks at
    the rows logged since the last one and at the settle window before them: a calm
    stretch that began earlier would have ended the run at an earlier call."""
    status_row, mode_row = servo.columns["status"].start, servo.columns["command"].start + Command.MODE
    last_occlusion = max((o.end for o in scenario.camera.occlusions), default=0.0)
    window = scenario.controller.settle_time + 2.0 * servo.spec.period
    window_rows = math.ceil(window / servo.spec.period) + 1
    converged, hold, ok = float(Mode.CONVERGED), float(Mode.HOLD), float(CarrierStatus.OK)
    checked = 0

    def settled_row(log, modes) -> int | None:
        """The first row since the last call at which the servo has been calm for the
        window, if any, from the logged modes; only a calm row can be one."""
        new = modes[checked:]
        if not ((new == converged) | (new == hold)).any():
            return None
        first = max(0, checked - window_rows)
        times, modes = log.sample_times()[first:], modes[first:]
        calm = ((modes == converged) | (modes == hold)) & (times >= last_occlusion)
        rows = np.arange(len(calm))
        since = np.maximum.accumulate(np.where(calm, 0, rows + 1))  # the first row of each calm stretch
        # The sample times carry the rounding of their sums: a window is reached within 1 ns.
        settled = np.flatnonzero(calm & (times - times[np.minimum(since, len(calm) - 1)] >= window - 1e-9))
        return first + int(settled[0]) if len(settled) else None

    def end_row(context) -> int | None:
        nonlocal checked
        log = servo.log.FindLog(context)
        data = log.data()
        status = data[status_row]
        stopped = np.flatnonzero(status[checked:] != ok)
        # A stop ends the run at the row after it, which holds the command of the tick
        # that saw the stop (HOLD): once that row is logged.
        end = checked + int(stopped[0]) + 1 if len(stopped) else None
        settled = settled_row(log, data[mode_row]) if until_settled else None
        if settled is not None and (end is None or settled < end):
            return settled
        if end is not None and end >= len(status):
            checked = end - 1  # the stop, found again at the next call
            return None
        checked = len(status)
        return end

    return end_row


WALL_PER_CHECK = 0.1  # s: wall time between two checks of should_stop and of the end of a run, at most
CHECK_EVERY = 50  # ticks: the most simulated between two checks (those past the end of a run are dropped)


def simulate(
    scenario: Scenario,
    should_stop=None,
    meshcat: Meshcat | None = None,
    realtime_rate=0.0,
    until_settled=False,
    built=None,
) -> Trajectory:
    """Runs the scenario's diagram for its duration, or until should_stop() returns True
    or the carrier stops following. With a meshcat, the run is drawn there, paced at
    realtime_rate times real time (0: as fast as possible). until_settled: the run also
    ends once the servo has been converged, or holding with no occlusion to come, for the
    scenario's controller.settle_time. built, if given, is called with the ServoDiagram
    once it is built, before the run.

    The simulator runs a few ticks at a time (at most CHECK_EVERY, and no more than
    WALL_PER_CHECK of wall time), with no Python callback between ticks; after each
    stretch it checks should_stop() and the logs for the tick at which the run ends
    (_end_of_run), and the ticks simulated beyond it are dropped."""
    try:
        servo = build_diagram(scenario, meshcat)
        simulator = Simulator(servo.diagram)
    except RuntimeError as e:  # a setting Drake refuses only once the systems are made
        raise ScenarioError(f"the diagram could not be built: {drake_message(e)}") from None
    if built is not None:
        built(servo)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_context()
    stop = should_stop or (lambda: False)
    period, duration = servo.spec.period, scenario.simulation.duration
    end_row = _end_of_run(servo, scenario, until_settled)
    ticks, stretch, end = 0, 1, None
    start = time.perf_counter()
    try:
        # One stretch at least, so that the log has a tick even when the stop came first.
        while end is None and context.get_time() < duration and not (ticks and stop()):
            began = time.perf_counter()
            ticks += stretch
            simulator.AdvanceTo(min(ticks * period, duration))
            end = end_row(context)
            per_tick = (time.perf_counter() - began) / stretch
            stretch = max(1, min(CHECK_EVERY, int(WALL_PER_CHECK / max(per_tick, 1e-9))))
    except RuntimeError as e:  # e.g. a robot model whose mass matrix is singular
        raise ScenarioError(f"the simulation failed at t = {context.get_time():.3f} s: {drake_message(e)}") from None
    wall_time = time.perf_counter() - start
    # The logger publishes at each tick before that tick's discrete update: row k holds
    # the measurements at t_k and the command of t_(k-1). Re-align so that row k pairs
    # the measurements at t_k with the command computed from them.
    kept = slice(None) if end is None else slice(end + 1)
    log = servo.log.FindLog(context)
    data = log.data().T[kept]
    rows = {key: data[:, columns] for key, columns in servo.columns.items()}
    status = int(rows["status"][-1, 0])
    rows = {key: data[1:] if key == "command" else data[:-1] for key, data in rows.items()}
    pose = rows["pose"].reshape(-1, 3, 4)  # [R_WC | p_WC]
    rotations, positions = pose[:, :, :3].copy(), pose[:, :, 3].copy()
    image_points, depth = project_poses(target_points(scenario), rotations, positions, true_intrinsics(scenario))
    faults = rows.get("faults", np.zeros((len(positions), 1 + servo.spec.n)))  # none without a chain
    return Trajectory(
        time=log.sample_times()[kept][:-1],
        camera_position=positions,
        camera_rotation=rotations,
        image_points=image_points,
        depth=depth,
        **Command.unpack(rows["command"]),
        frame_dropped=faults[:, 0] > 0.5,
        wrong_matches=faults[:, 1:] > 0.5,
        carrier_status=rows["status"][:, 0].astype(int),
        wall_time=wall_time,
        arm=servo.carrier.record(rows, status),
        camera_frames=servo.frame_keeper.frames if servo.frame_keeper else [],
    )
