"""Loading a scenario file and checking that it can be simulated as the paper intends.

Every problem is a ScenarioError whose message names it in one line.
"""

import dataclasses
import math
import os
import re
import sys
import typing
from dataclasses import field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
from pydrake.geometry import EquirectangularMap, RenderEngineVtkParams
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import AddModel, AddWeld, ModelDirective
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from drake_vs.core.camera import normalize, project
from drake_vs.core.estimation import EstimateStatus, estimate_relative_pose
from drake_vs.core.laws import LAWS
from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.scenario.files import (
    ScenarioError,
    check_unquoted_numbers,
    parse_yaml,
    read_text,
    regular_file,
    yaml_error,
)
from drake_vs.scenario.quantities import (
    cbf_config,
    hand_eye_transform,
    image_bands,
    initial_pose,
    render_config,
    target_points,
    true_intrinsics,
)
from drake_vs.scenario.schema import (
    IMAGE_ERRORS,
    MEASUREMENTS,
    PA10_URL,
    SPEEDS,
    STANDARD_GRAVITY,
    GainsConfig,
    RobotConfig,
    Scenario,
)
from drake_vs.scenario.spec import scenario_law

MAX_ROTATION = 1e3  # rad: a longer rotation vector has lost its precision (and is a typo)
MAX_MAGNITUDE = 1e6  # every number of a scenario (m, px, s, gains): beyond this, a typo that overflows
MAX_POINTS = 4096  # target points
MAX_OCCLUSIONS = 1000  # entries of camera.occlusions (each checked at every tick)
MAX_PLANT_STEPS = 400_000  # the arm's plant steps in one run (10,000 s at 25 ms), unless asked for more
CONTACT_APPROXIMATIONS = ("tamsi", "sap", "similar", "lagged")
MAX_TICKS = 200_000  # control ticks in one run (10,000 s at 50 ms) unless asked for more
MAX_TRAJECTORY_BYTES = 256 * 2**20  # the trajectory's arrays in one run, unless asked for more


OVERRIDES = Path("--set")  # how a command line's overrides are named in messages


def load_scenario(path, overrides: str | None = None) -> Scenario:
    """Reads and checks a scenario file in layers, as Drake's examples/hardware_sim
    loads its scenario: the schema's defaults, then the file, then `overrides` (YAML of
    keys that replace the file's, from a command line's --set); raises ScenarioError
    naming the problem."""
    path = Path(path)
    text = read_text(path, "scenario file")
    if not text.strip():
        raise ScenarioError(f"{path}: empty scenario file")
    if overrides is not None and not overrides.strip():
        raise ScenarioError(f"{OVERRIDES} is empty: give scenario keys as YAML, e.g. {{simulation: {{duration: 30}}}}")
    scenario, raws = None, []
    for where, layer in ((path, text), (OVERRIDES, overrides)):
        if layer is None:
            continue
        check_unquoted_numbers(where, Scenario, parse_yaml(where, layer))
        raws.append(_raw_yaml(where, layer))
        scenario = _typed(where, layer, raws[-1], scenario)
    try:
        return _completed(path, scenario, raws)
    except ScenarioError as e:
        # the file alone without the error: the overrides' error
        blamed = OVERRIDES if overrides is not None and _passes(path, text, raws[0]) else path
        raise ScenarioError(f"{blamed}: {e}") from None


def _completed(path: Path, scenario: Scenario, raws: list) -> Scenario:
    """The scenario read from the file at path (and overrides: raws, their YAML data)
    with its earlier fields moved and its files made absolute, checked."""
    for raw in raws:
        _check_render_keys(raw)
    _migrate_controller(scenario.controller)
    if scenario.robot is not None:
        _migrate_robot(scenario.robot)
        scenario.robot.packages = [str((path.parent / p).resolve()) for p in scenario.robot.packages]
    if scenario.controller.law_file is not None:
        scenario.controller.law_file = str((path.parent / scenario.controller.law_file).resolve())
    check_scenario(scenario)
    return scenario


def _passes(path: Path, text: str, raw) -> bool:
    """Whether the scenario file alone is one that load_scenario accepts."""
    try:
        _completed(path, _typed(path, text, raw, None), [raw])
    except ScenarioError:
        return False
    return True


RENDER_INTRINSICS = ("width", "height", "focal", "center_x", "center_y")
# What the rendered camera takes of Drake's CameraConfig: it renders at every control
# tick, in colour, from the carrier's camera frame.
RENDER_FIELDS = ("renderer_name", "renderer_class", "background", "clipping_near", "clipping_far", "z_near", "z_far")


def _check_render_keys(raw) -> None:
    """camera.render (Drake's CameraConfig) sets only RENDER_FIELDS: the image size and
    intrinsics are camera.width, height and K (Scenario.render_config), and the pose,
    rate and channels are the rendered camera's own."""
    camera = raw.get("camera") if isinstance(raw, dict) else None
    render = camera.get("render") if isinstance(camera, dict) else None
    for key in render if isinstance(render, dict) else ():
        if key in RENDER_INTRINSICS:
            raise ScenarioError(
                f"camera.render.{key}: the rendered image's size and intrinsics are camera.width, height and K"
            )
        if key not in RENDER_FIELDS:
            raise ScenarioError(
                f"camera.render.{key}: the rendered camera takes only {', '.join(RENDER_FIELDS)} "
                "(it renders in colour at every control tick, from the carrier's camera frame)"
            )


def _migrate_controller(controller) -> None:
    """Moves controller.vpc.max_twist, the earlier bound of vpc's plan alone, to
    controller.max_twist, the budget of every law (which vpc's plan keeps too); both
    given, they must agree."""
    vpc = getattr(controller, "vpc", None)
    if vpc is None or vpc.max_twist is None:
        return
    if controller.max_twist is not None and list(controller.max_twist) != list(vpc.max_twist):
        raise ScenarioError(
            "controller.vpc.max_twist is the earlier form of controller.max_twist; give one of them, not both"
        )
    controller.max_twist, vpc.max_twist = list(vpc.max_twist), None


def _migrate_robot(robot: RobotConfig) -> None:
    """Moves the fields of earlier scenario files to where they are read now:
    robot.time_step to robot.plant.time_step, and the PA10-like arm at base_position and
    base_rotation to the directives that add it and weld its base there (with gravity
    along the base's -z)."""
    if robot.time_step is not None:
        robot.plant.time_step, robot.time_step = robot.time_step, None
    legacy = robot.base_position is not None or robot.base_rotation is not None
    if robot.directives:
        if legacy:
            raise ScenarioError(
                "robot.base_position and base_rotation are the earlier form of robot.directives: "
                "with directives, weld the base in an add_weld"
            )
        return
    defaults = RobotConfig()
    for name in ("packages", "model_instance", "camera_frame", "gravity"):
        if getattr(robot, name) != getattr(defaults, name):
            raise ScenarioError(
                f"robot.{name} needs robot.directives: without them the robot is the earlier form's "
                "PA10-like arm (base_position, base_rotation)"
            )
    position = [0.0, 0.0, 0.0] if robot.base_position is None else robot.base_position
    rotation = [0.0, 0.0, 0.0] if robot.base_rotation is None else robot.base_rotation
    if len(position) != 3 or len(rotation) != 3:
        raise ScenarioError("robot.base_position and robot.base_rotation must have 3 entries")
    check_magnitudes(robot)
    _check_rotation("robot.base_rotation", rotation)
    X_WB = RigidTransform(rotation_from_exponential(rotation), position)
    robot.directives = [
        ModelDirective(add_model=AddModel(name="pa10", file=PA10_URL)),
        ModelDirective(add_weld=AddWeld(parent="world", child="pa10::base", X_PC=Transform(X_WB))),
    ]
    robot.gravity = (X_WB.rotation() @ np.array([0.0, 0.0, -STANDARD_GRAVITY])).tolist()
    robot.model_instance = "pa10"
    robot.base_position = robot.base_rotation = None


def _typed(path: Path, text: str, raw, defaults: Scenario | None) -> Scenario:
    """The Scenario of a layer's YAML over `defaults` (None: the schema's own)."""
    try:
        return yaml_load_typed(schema=Scenario, data=text, defaults=defaults or Scenario())
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        lines = ["expected a mapping of fields"] if isinstance(e, AssertionError) else str(e).strip().splitlines()
        lines = lines or [type(e).__name__]
        if "incompatible function arguments" in lines[0]:  # a Drake type's field, from its Python binding
            lines = ["a value of the wrong type or size"]
        field_name = _first_bad_field(Scenario, raw)
        where = f"{field_name}: " if field_name else ""
        raise ScenarioError(f"{path}: invalid scenario: {where}{lines[0]}") from None


def _raw_yaml(path: Path, text: str):
    """The file as plain YAML data (parse_yaml has checked its syntax and shape)."""
    try:
        return yaml_load(data=text)
    except yaml.YAMLError as e:
        raise yaml_error(path, e) from None


def _first_bad_field(schema, data, prefix: str = ""):
    """The dotted name of the first field of raw YAML data that `schema` rejects, or None."""
    if not isinstance(data, dict):
        return None
    unknown = sorted(set(data) - {f.name for f in dataclasses.fields(schema)})
    if unknown:
        return prefix + str(unknown[0])
    for f in dataclasses.fields(schema):
        if f.name not in data:
            continue
        name = prefix + f.name
        # X | None: X
        kind = next((t for t in typing.get_args(f.type) if dataclasses.is_dataclass(t)), f.type)
        if dataclasses.is_dataclass(kind):
            found = _first_bad_field(kind, data[f.name], name + ".") if isinstance(data[f.name], dict) else name
        else:
            if f.default_factory is not dataclasses.MISSING:  # the field alone, with its own default
                default = field(default_factory=f.default_factory)
            else:
                default = field(default=None if f.default is dataclasses.MISSING else f.default)
            single = dataclasses.make_dataclass("Field", [(f.name, f.type, default)])
            try:
                yaml_load_typed(schema=single, data=yaml_dump({f.name: data[f.name]}))
                found = None
            except Exception:
                found = name
        if found:
            return found
    return None


def float_fields(obj, name: str = ""):
    """(name, value) of every float in a scenario, e.g. ("target.points[0][2]", 1.0)."""
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from float_fields(getattr(obj, f.name), f"{name}.{f.name}" if name else f.name)
    elif isinstance(obj, list):
        for i, item in enumerate(obj):
            yield from float_fields(item, f"{name}[{i}]")
    elif isinstance(obj, float):
        yield name, obj


def _check_intrinsics(name: str, K) -> None:
    if len(K) != 3 or any(len(row) != 3 for row in K):
        raise ScenarioError(f"camera.{name} must be a 3x3 matrix (3 rows of 3 numbers)")
    K = np.asarray(K, dtype=float)
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        raise ScenarioError(f"camera.{name} must have last row [0, 0, 1]")
    if abs(np.linalg.det(K)) < 1e-9 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ScenarioError(f"camera.{name} is singular or has a non-positive focal length")


def _check_rotation(name: str, theta) -> None:
    norm = math.hypot(*theta)  # without overflow
    if not norm <= MAX_ROTATION:
        raise ScenarioError(
            f"{name} has norm {norm:.3g} rad; exponential coordinates must be at most {MAX_ROTATION:g} rad"
        )


def check_magnitudes(config) -> None:
    """Raises ScenarioError for a number of a scenario (or a sweep) that is not finite
    or beyond MAX_MAGNITUDE."""
    for name, value in float_fields(config):
        if not math.isfinite(value):
            raise ScenarioError(f"{name} is not a finite number ({value})")
        if abs(value) > MAX_MAGNITUDE:
            raise ScenarioError(f"{name} is {value:g}; numbers of a scenario are at most {MAX_MAGNITUDE:g} in size")


def check_run_length(s: Scenario) -> None:
    """Raises ScenarioError for a run longer than MAX_TICKS control ticks, whose
    trajectory would exceed MAX_TRAJECTORY_BYTES (about 8 (3n + 48) bytes a tick), or
    with more than MAX_PLANT_STEPS steps of the arm's plant."""
    ticks = s.simulation.duration / s.controller.period
    size = ticks * 8 * (3 * len(s.target.points) + 48)
    if s.robot is not None and s.simulation.duration / s.robot.plant.time_step > MAX_PLANT_STEPS:
        raise ScenarioError(
            f"the run has {s.simulation.duration / s.robot.plant.time_step:.3g} plant steps; the limit is "
            f"{MAX_PLANT_STEPS:,} (raise robot.plant.time_step, shorten simulation.duration, or pass --allow-long)"
        )
    if ticks > MAX_TICKS or size > MAX_TRAJECTORY_BYTES:
        raise ScenarioError(
            f"the run has {ticks:.3g} control ticks and a {size / 2**20:.3g} MiB trajectory; the limits are "
            f"{MAX_TICKS:,} ticks and {MAX_TRAJECTORY_BYTES / 2**20:g} MiB (shorten simulation.duration, "
            "or pass --allow-long)"
        )


def with_overrides(s: Scenario, law: str | None = None, duration: float | None = None) -> Scenario:
    """The scenario with controller.law and simulation.duration [s] replaced where given,
    checked again if anything was (load_scenario checked the file as written)."""
    if law is not None:
        s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, law=law))
    if duration is not None:
        s = dataclasses.replace(s, simulation=dataclasses.replace(s.simulation, duration=duration))
    if law is not None or duration is not None:
        check_scenario(s)
    return s


def check_scenario(s: Scenario) -> None:
    """Raises ScenarioError for a scenario that cannot be simulated as the paper intends."""
    check_magnitudes(s)
    cam, ctl = s.camera, s.controller
    if cam.width <= 0 or cam.height <= 0:
        raise ScenarioError("camera.width and camera.height must be positive")
    _check_intrinsics("K", cam.K)
    if cam.K_estimate is not None:
        _check_intrinsics("K_estimate", cam.K_estimate)
    if cam.pixel_noise < 0:
        raise ScenarioError("camera.pixel_noise must be non-negative")
    if len(cam.occlusions) > MAX_OCCLUSIONS:
        raise ScenarioError(f"camera.occlusions has {len(cam.occlusions)} entries; at most {MAX_OCCLUSIONS}")
    for o in cam.occlusions:
        if not 0 <= o.start < o.end or any(not 0 <= i < len(s.target.points) for i in o.points):
            raise ScenarioError("camera.occlusions need 0 <= start < end and indices of target points")
        if len(o.points) > len(s.target.points):
            raise ScenarioError("camera.occlusions: an entry lists more points than there are target points")
    if len(s.initial_camera.rotation) != 3 or len(s.initial_camera.position) != 3:
        raise ScenarioError("initial_camera.rotation and initial_camera.position must have 3 entries")
    _check_rotation("initial_camera.rotation", s.initial_camera.rotation)
    _check_laws(s)
    if ctl.image_error not in IMAGE_ERRORS:
        raise ScenarioError(f"controller.image_error must be one of {', '.join(IMAGE_ERRORS)}")
    for name in ("period", "inner_band", "outer_band", "rotation_threshold", "stop_error"):
        if getattr(ctl, name) <= 0:
            raise ScenarioError(f"controller.{name} must be positive, got {getattr(ctl, name)}")
    if isinstance(ctl.terminal_error, str) and ctl.terminal_error != "auto":
        raise ScenarioError(f"controller.terminal_error must be a number or auto, got {ctl.terminal_error!r}")
    for name in ("settle_time", "pixel_noise", "hysteresis", "dwell", "max_retreat", "terminal_error"):
        value = getattr(ctl, name)
        if isinstance(value, float) and value < 0:
            raise ScenarioError(f"controller.{name} must be non-negative, got {value}")
    _check_chain(s)
    if ctl.max_acceleration is not None and (len(ctl.max_acceleration) != 2 or min(ctl.max_acceleration) <= 0):
        raise ScenarioError(
            f"controller.max_acceleration must be [rad/s^2, m/s^2], both positive, got {ctl.max_acceleration}"
        )
    if ctl.max_twist is not None and (len(ctl.max_twist) != 2 or min(ctl.max_twist) <= 0):
        raise ScenarioError(f"controller.max_twist must be [rad/s, m/s], both positive, got {ctl.max_twist}")
    if ctl.speed not in SPEEDS:
        raise ScenarioError(f"controller.speed must be one of {', '.join(SPEEDS)}, got {ctl.speed!r}")
    if ctl.speed == "fastest" and ctl.max_twist is None:
        raise ScenarioError(
            "controller.speed fastest runs as fast as the budget allows: give controller.max_twist [rad/s, m/s]"
        )
    for f in dataclasses.fields(GainsConfig):
        if getattr(ctl.gains, f.name) <= 0:
            raise ScenarioError(f"controller.gains.{f.name} must be positive")
    _check_cbf(s)
    if 2 * (ctl.inner_band + ctl.outer_band) >= min(cam.width, cam.height):
        raise ScenarioError("controller.inner_band + outer_band leave no area A0 in the image")
    if s.simulation.duration <= 0:
        raise ScenarioError("simulation.duration must be positive")
    if s.simulation.duration < ctl.period:
        raise ScenarioError(
            f"simulation.duration ({s.simulation.duration:g} s) is shorter than one control period ({ctl.period:g} s)"
        )
    if s.simulation.seed < 0:
        raise ScenarioError("simulation.seed must be non-negative")
    if s.robot is not None:
        _check_robot(s.robot)
        if s.robot.plant.time_step > ctl.period:
            raise ScenarioError(
                f"robot.plant.time_step ({s.robot.plant.time_step:g} s) is longer than the control period "
                f"({ctl.period:g} s): the plant would not move between ticks"
            )
    if cam.measurement not in MEASUREMENTS:
        raise ScenarioError(f"camera.measurement must be one of {', '.join(MEASUREMENTS)}, got {cam.measurement!r}")
    if cam.measurement == "rendered":
        _check_rendered(s)
    _check_points(s)


MAX_LATENCY_TICKS = 20  # a latency of at most this many control periods (1 s at 50 ms)
MIN_FRAME_TIMEOUT_TICKS = 1  # the controller waits at least a period for a frame
MAX_FRAME_TIMEOUT_TICKS = 40  # and goes on from its prediction for at most this many (2 s at 50 ms)


def _check_laws(s: Scenario) -> None:
    """controller.law names a law, and every law's section given (whichever law runs: a
    sweep may run them all) is one it takes."""
    try:
        running = scenario_law(s)
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    for law in (*LAWS.values(), running):
        section = getattr(s.controller, law.name, None) if law.config and not law.filters else None
        where = f"controller.{law.name}"
        if law is running and law.name not in LAWS and law.config is not None:
            where = "controller.law_parameters"
            try:
                section = law.section(s)
            except TypeError:
                fields = ", ".join(f.name for f in dataclasses.fields(law.config))
                raise ScenarioError(f"{where}: the law {law.name} takes {fields or 'none'}") from None
        problem = law.check(section, s) if section is not None and law.check else None
        if problem:
            raise ScenarioError(f"{where}: {problem}")


def _check_chain(s: Scenario) -> None:
    """The camera's chain and what the controller assumes of it: latencies that are whole
    periods, at most MAX_LATENCY_TICKS; probabilities in [0, 1); a frame timeout of at
    least a period."""
    cam, ctl = s.camera, s.controller
    for name, latency in (("camera.latency", cam.latency), ("controller.latency", ctl.latency)):
        if latency is None:
            continue
        ticks = latency / ctl.period
        if latency < 0:
            raise ScenarioError(f"{name} must be non-negative, got {latency}")
        if abs(ticks - round(ticks)) > 1e-6:
            raise ScenarioError(f"{name} ({latency:g} s) must be a multiple of controller.period ({ctl.period:g} s)")
        if round(ticks) > MAX_LATENCY_TICKS:
            raise ScenarioError(
                f"{name} is {round(ticks)} control periods; at most {MAX_LATENCY_TICKS} "
                f"({MAX_LATENCY_TICKS * ctl.period:g} s) are simulated and compensated"
            )
    for name in ("frame_drop", "outliers"):
        if not 0 <= getattr(cam, name) < 1:
            raise ScenarioError(f"camera.{name} is a probability in [0, 1), got {getattr(cam, name)}")
    if ctl.frame_timeout is not None and not (
        MIN_FRAME_TIMEOUT_TICKS <= ctl.frame_timeout / ctl.period <= MAX_FRAME_TIMEOUT_TICKS
    ):
        raise ScenarioError(
            f"controller.frame_timeout must be from one to {MAX_FRAME_TIMEOUT_TICKS} control periods "
            f"({ctl.period:g} to {MAX_FRAME_TIMEOUT_TICKS * ctl.period:g} s), got {ctl.frame_timeout}"
        )


# Beyond this, the filter's rows span more than 10^4 in scale (their translational part
# goes as 1/Z), and a depth known only within a factor of 100 either way keeps nothing.
MAX_DEPTH_RATIO = 100.0


def _check_cbf(s: Scenario) -> None:
    cbf, period = cbf_config(s), s.controller.period
    if not 0 < cbf.margin < min(s.camera.width, s.camera.height) / 2:
        raise ScenarioError(f"controller.cbf.margin must be positive and leave part of the image, got {cbf.margin}")
    if not 0 < cbf.alpha * period <= 1:
        raise ScenarioError(
            f"controller.cbf.alpha must be in (0, 1/period] = (0, {1 / period:g}] 1/s (the barrier is "
            f"sampled every period), got {cbf.alpha}"
        )
    if not 1 <= cbf.depth_ratio <= MAX_DEPTH_RATIO:
        raise ScenarioError(
            f"controller.cbf.depth_ratio must be in [1, {MAX_DEPTH_RATIO:g}] (depths from Z*/ratio to Z* ratio), "
            f"got {cbf.depth_ratio}"
        )


MAX_RENDERED_SIDE = 4096  # px: a rendered image is held in memory at every tick
MAX_RENDERED_POINTS = 32  # markers the detector tells apart by hue (closer hues run together)
MIN_MARKER_RADIUS = 1e-6  # m: Drake scales the marker's mesh by it and refuses a scale below 1e-8


def _check_rendered(s: Scenario) -> None:
    cam = s.camera
    if max(cam.width, cam.height) > MAX_RENDERED_SIDE:
        raise ScenarioError(f"camera.width and height are at most {MAX_RENDERED_SIDE} px for a rendered camera")
    if len(s.target.points) > MAX_RENDERED_POINTS:
        raise ScenarioError(
            f"target.points has {len(s.target.points)} points; a rendered camera tells at most "
            f"{MAX_RENDERED_POINTS} markers apart by colour"
        )
    if cam.K[0][1] != 0:
        raise ScenarioError("camera.K has a skew (K[0][1]), which a rendered camera cannot have")
    if cam.pixel_noise != 0 or cam.occlusions:
        raise ScenarioError(
            "camera.pixel_noise and camera.occlusions are for the analytic camera "
            "(a rendered camera's points are hidden by the scene itself)"
        )
    if not MIN_MARKER_RADIUS <= cam.marker_radius:
        raise ScenarioError(f"camera.marker_radius must be at least {MIN_MARKER_RADIUS:g} m, got {cam.marker_radius}")
    try:
        import cv2  # noqa: F401
    except ImportError:
        raise ScenarioError("camera.measurement rendered needs OpenCV: pip install 'drake_vs[vision]'") from None
    renderer = cam.render.renderer_class if cam.render is not None else ""
    if renderer not in ("", "RenderEngineVtk") and not isinstance(renderer, RenderEngineVtkParams):
        raise ScenarioError("camera.render.renderer_class: the rendered camera uses RenderEngineVtk (headless)")
    if isinstance(renderer, RenderEngineVtkParams):
        _check_vtk_params(renderer)
    try:
        render_config(s).MakeCameras()
    except (RuntimeError, ValueError) as e:
        raise ScenarioError(f"camera.render: {str(e).strip().splitlines()[0]}") from None


MAX_SHADOW_MAP = 8192  # px a side: VTK smashes its stack on a map of 10^9
MAX_ENVIRONMENT_MAP = 16384  # px a side of an environment map's image
VTK_BACKENDS = ("", "EGL", "GLX", "Cocoa") if sys.platform == "darwin" else ("", "EGL", "GLX")


def _check_vtk_params(params: RenderEngineVtkParams) -> None:
    """camera.render.renderer_class's RenderEngineVtkParams where VTK would crash (a
    segmentation fault, a smashed stack) or print errors instead of raising."""
    where = "camera.render.renderer_class"
    if params.backend not in VTK_BACKENDS:
        raise ScenarioError(f"{where}.backend must be one of {VTK_BACKENDS}, got {params.backend!r}")
    if params.backend == "GLX" and not os.environ.get("DISPLAY"):
        raise ScenarioError(f"{where}.backend GLX needs an X display, and DISPLAY is not set (EGL renders headless)")
    if not 1 <= params.shadow_map_size <= MAX_SHADOW_MAP:
        raise ScenarioError(
            f"{where}.shadow_map_size must be in [1, {MAX_SHADOW_MAP}] px, got {params.shadow_map_size}"
        )
    texture = params.environment_map.texture if params.environment_map is not None else None
    if isinstance(texture, EquirectangularMap):
        _check_environment_image(f"{where}.environment_map.texture.path", texture.path)


def _check_environment_image(where: str, path: str) -> None:
    """An environment map VTK can read: a regular PNG, JPEG or Radiance HDR file holding an
    image of at most MAX_ENVIRONMENT_MAP px a side (on anything else VTK crashes)."""
    try:
        regular_file(path, "environment map")
    except ScenarioError as e:
        raise ScenarioError(f"{where}: {e}") from None
    size = image_size(path)
    if size is None:
        raise ScenarioError(f"{where}: {path} is not a PNG, JPEG or Radiance HDR image")
    if max(size) > MAX_ENVIRONMENT_MAP:
        raise ScenarioError(f"{where}: {path} is {size[0]} x {size[1]} px; at most {MAX_ENVIRONMENT_MAP} a side")
    import cv2

    if cv2.imread(path, cv2.IMREAD_UNCHANGED) is None:
        raise ScenarioError(f"{where}: {path} is not an image that can be read")


def image_size(path: str) -> tuple[int, int] | None:
    """(width, height) [px] of a PNG, JPEG or Radiance HDR file from its header alone, or
    None for anything else: a size is known before an image is decoded."""
    with open(path, "rb") as f:
        head = f.read(65536)
    if head.startswith(b"\x89PNG\r\n\x1a\n") and head[12:16] == b"IHDR":
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    if head.startswith((b"#?RADIANCE", b"#?RGBE")):
        found = re.search(rb"\n\n[-+]Y (\d+) [-+]X (\d+)\n", head)
        return (int(found.group(2)), int(found.group(1))) if found else None
    if head.startswith(b"\xff\xd8"):
        i = 2
        while i + 9 < len(head) and head[i] == 0xFF:
            marker, length = head[i + 1], int.from_bytes(head[i + 2 : i + 4], "big")
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # a start of frame
                return int.from_bytes(head[i + 7 : i + 9], "big"), int.from_bytes(head[i + 5 : i + 7], "big")
            i += 2 + length
    return None


def _check_robot(robot: RobotConfig) -> None:
    """The robot section's own numbers; what needs the model (frames, joints, reach) is
    checked when the carrier is built (drake_vs.carriers.arm)."""
    if robot.time_step is not None or robot.base_position is not None or robot.base_rotation is not None:
        raise ScenarioError(
            "robot.time_step, base_position and base_rotation are earlier fields (load_scenario moves them)"
        )
    kinds = ("add_model", "add_model_instance", "add_frame", "add_weld", "add_collision_filter_group", "add_directives")
    for i, d in enumerate(robot.directives):
        given = [kind for kind in kinds if getattr(d, kind) is not None]
        if len(given) != 1:
            raise ScenarioError(f"robot.directives[{i}] must be one directive ({', '.join(kinds)}), got {len(given)}")
    if not any(d.add_model is not None or d.add_directives is not None for d in robot.directives):
        raise ScenarioError("robot.directives add no model (add_model, or add_directives of a file that does)")
    if isinstance(robot.packages, str):
        raise ScenarioError("robot.packages must be a list of package.xml files")
    for i, d in enumerate(robot.directives):
        poses = [
            ("add_weld.X_PC", d.add_weld and d.add_weld.X_PC),
            ("add_frame.X_PF", d.add_frame and d.add_frame.X_PF),
        ]
        for name, X in poses:
            if X is not None and not _finite_pose(X):
                raise ScenarioError(
                    f"robot.directives[{i}].{name} is not a pose of finite numbers within {MAX_MAGNITUDE:g}"
                )
    for package_xml in robot.packages:
        if not Path(package_xml).is_file():
            raise ScenarioError(f"robot.packages: there is no file {package_xml}")
    if len(robot.gravity) != 3:
        raise ScenarioError("robot.gravity must have 3 entries [m/s^2]")
    if not 0 < robot.plant.time_step <= MAX_MAGNITUDE:
        raise ScenarioError(f"robot.plant.time_step must be positive (a discrete plant), got {robot.plant.time_step}")
    if robot.plant.discrete_contact_approximation not in CONTACT_APPROXIMATIONS:
        raise ScenarioError(
            f"robot.plant.discrete_contact_approximation must be one of {', '.join(CONTACT_APPROXIMATIONS)}, "
            f"got {robot.plant.discrete_contact_approximation!r}"
        )
    _check_plant_config(robot.plant)
    for name in ("joint_stiffness", "joint_damping"):
        if getattr(robot, name) <= 0:
            raise ScenarioError(f"robot.{name} must be positive, got {getattr(robot, name)}")
    if robot.hand_eye_error is not None:
        _check_hand_eye_error(robot.hand_eye_error)


MAX_HAND_EYE_TRANSLATION = 0.1  # m: a camera mount calibrated worse than this is not calibrated
MAX_HAND_EYE_ROTATION = 0.5  # rad (29 deg)


def _check_hand_eye_error(error) -> None:
    for name, bound, unit in (
        ("translation", MAX_HAND_EYE_TRANSLATION, "m"),
        ("rotation", MAX_HAND_EYE_ROTATION, "rad"),
    ):
        value = getattr(error, name)
        if len(value) != 3:
            raise ScenarioError(f"robot.hand_eye_error.{name} must have 3 entries [{unit}], got {len(value)}")
        if np.linalg.norm(value) > bound:
            raise ScenarioError(
                f"robot.hand_eye_error.{name} is {np.linalg.norm(value):g} {unit}; at most {bound:g} {unit} "
                "(a mount off by more is not calibrated)"
            )


def _check_plant_config(config: MultibodyPlantConfig) -> None:
    """robot.plant as Drake takes it: its tolerances positive, and every field one that
    Drake's AddMultibodyPlant accepts (it would throw, or fail an assertion, later)."""
    for name in ("penetration_allowance", "stiction_tolerance"):
        if not getattr(config, name) > 0:
            raise ScenarioError(f"robot.plant.{name} must be positive, got {getattr(config, name)}")
    if not config.sap_near_rigid_threshold >= 0:
        raise ScenarioError(
            f"robot.plant.sap_near_rigid_threshold must be non-negative, got {config.sap_near_rigid_threshold}"
        )
    try:
        AddMultibodyPlant(config, DiagramBuilder())
    except (RuntimeError, ValueError) as e:
        message = re.sub(r"^Failure at \S+ in \S+: ", "", str(e).strip().splitlines()[0])
        raise ScenarioError(f"robot.plant: {message}") from None


def _finite_pose(X: Transform) -> bool:
    """Whether a directive's pose (schema Transform) is finite numbers within MAX_MAGNITUDE."""
    try:
        matrix = X.GetDeterministicValue().GetAsMatrix34()
    except (RuntimeError, ValueError):
        return False
    return bool(np.all(np.isfinite(matrix)) and np.abs(matrix).max() <= MAX_MAGNITUDE)


def out_of_view(s: Scenario, X_WC: RigidTransform, camera: str = "camera") -> str | None:
    """Why a camera at X_WC (named `camera`) does not see every target point: the first
    point behind it or outside its image, named; None when it sees them all."""
    pixels, depths = project(target_points(s), X_WC, true_intrinsics(s))
    distances = image_bands(s).distances(pixels)
    if np.any(depths <= 0):
        return f"target.points[{int(np.argmin(depths))}] (counted from 0) is behind the {camera}"
    if np.any(distances < 0):
        return f"target.points[{int(np.argmin(distances))}] (counted from 0) is outside the image of the {camera}"
    return None


def _check_start_in_view(s: Scenario) -> None:
    """Every point in view at the start: of the initial camera and, with
    robot.hand_eye_error, of the true camera whose images the servo sees."""
    X_WC = initial_pose(s)
    problem = out_of_view(s, X_WC, "initial camera")
    error = s.robot.hand_eye_error if s.robot is not None else None
    if problem is None and error is not None:
        problem = out_of_view(s, X_WC @ hand_eye_transform(error), "true initial camera (robot.hand_eye_error)")
    if problem is not None:
        raise ScenarioError(problem)


def _check_points(s: Scenario) -> None:
    if any(len(p) != 3 for p in s.target.points):
        raise ScenarioError("every target point must have 3 coordinates [x, y, z]")
    p_WP = target_points(s)
    if len(p_WP) > MAX_POINTS:
        raise ScenarioError(f"target.points has {len(p_WP)} points; at most {MAX_POINTS} are supported")
    if len(p_WP) < 8:
        raise ScenarioError(f"target.points has {len(p_WP)} points; the 8-point algorithm needs at least 8")
    spread = np.linalg.svd(p_WP - p_WP.mean(axis=0), compute_uv=False)
    if spread[2] < 1e-6 * spread[0]:
        raise ScenarioError("target.points are coplanar (or collinear): the essential matrix is not determined")
    bands, K = image_bands(s), true_intrinsics(s)
    desired, depths = project(p_WP, RigidTransform(), K)
    if np.any(depths <= 0):
        raise ScenarioError("a target point is behind the desired camera (z <= 0)")
    if np.any(bands.distances(desired) < bands.inner + bands.outer):
        raise ScenarioError("the desired view is not inside A0 (assumption 2): a point lies in the bands")
    if scenario_law(s).filters and np.any(bands.distances(desired) < cbf_config(s).margin):
        raise ScenarioError(
            "the desired view is not controller.cbf.margin inside the image: the goal breaks the barrier"
        )
    _check_start_in_view(s)
    initial = project(p_WP, initial_pose(s), K)[0]
    K_inv = np.linalg.inv(K)
    pose = estimate_relative_pose(normalize(initial, K_inv), normalize(desired, K_inv), K)
    if pose.status == EstimateStatus.DEGENERATE:
        raise ScenarioError(
            "target.points are degenerate for the 8-point algorithm (rank-deficient system, "
            "e.g. a symmetric cube): the pose is not determined"
        )
