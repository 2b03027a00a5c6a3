"""Scenario files: dataclass schemas for Drake's yaml_load_typed, and their checks.

The world frame W is the desired camera frame. Every length is in metres, every angle
in radians, every image quantity in pixels.
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.camera import normalize, project
from drake_vs.estimation import EstimateStatus, estimate_relative_pose
from drake_vs.motion import integrate_body_twist
from drake_vs.servo import ServoCore, ServoSpec, noise_image_error
from drake_vs.switching import LAWS, Gains, ImageBands, Mode, ibvs_twist, pose_twist

IMAGE_ERRORS = ("mean_norm", "mean_squared_norm")
PAPER_K = [[320.0, 0.0, 160.0], [0.0, 200.0, 100.0], [0.0, 0.0, 1.0]]


class ScenarioError(ValueError):
    """A scenario that cannot be simulated; the message names the problem."""


@dataclass
class OcclusionConfig:
    start: float = 0.0  # s
    end: float = 0.0  # s
    points: list[int] = field(default_factory=list)  # indices of the target points hidden over [start, end)


@dataclass
class CameraConfig:
    width: int = 320  # image width [px]
    height: int = 200  # image height [px]
    K: list[list[float]] = field(default_factory=lambda: [row[:] for row in PAPER_K])  # true intrinsics
    K_estimate: list[list[float]] | None = None  # what the controller believes; default K
    pixel_noise: float = 0.0  # standard deviation of Gaussian pixel noise [px]
    occlusions: list[OcclusionConfig] = field(default_factory=list)  # points missing from the measurement


@dataclass
class TargetConfig:
    points: list[list[float]] = field(default_factory=list)  # (n, 3) [m], desired camera frame


@dataclass
class InitialCameraConfig:
    rotation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # exp. coords of R_WC [rad]
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # p_WC [m]


@dataclass
class GainsConfig:
    rotation: float = 0.1  # lambda_r [1/s]
    translation: float = 0.1  # lambda_t [m/s per unit image error]
    backward: float = 0.1  # lambda_b [m/s per unit image error]
    image: float = 0.1  # IBVS gain [1/s]


@dataclass
class ControllerConfig:
    law: str = "switching"  # switching | pbvs | ibvs
    period: float = 0.05  # control period [s]
    inner_band: float = 5.0  # A1 thickness [px]
    outer_band: float = 5.0  # A2 thickness [px]
    rotation_threshold: float = 0.1  # |r| below which S1 is used with points in A1 [rad]
    gains: GainsConfig = field(default_factory=GainsConfig)
    image_error: str = "mean_norm"  # mean_norm | mean_squared_norm (the literal eq. 2)
    # Image error below which the servo is at the goal [normalised units]; raised to twice
    # the error that the assumed pixel noise alone gives, which it could never go below.
    stop_error: float = 1e-3
    settle_time: float = 1.0  # converged: at the goal for this long at the end of the run [s]
    pixel_noise: float | None = None  # measurement noise the estimator assumes [px]; default camera.pixel_noise
    hysteresis: float = 2.0  # a state of Table I is left only once the points are this far past a band edge [px]
    dwell: float = 0.5  # shortest time in a state of Table I before a switch that restricts no more [s]
    max_retreat: float = 5.0  # longest backward motion waiting for a point that left the image [s]
    terminal_error: float = 0.0  # below this image error, with every point in A0, finish with IBVS; 0: never


@dataclass
class SimulationConfig:
    duration: float = 120.0  # simulated time [s]
    seed: int = 0  # seed of the pixel noise


@dataclass
class RobotConfig:
    """The eye-in-hand arm (PA10-like) carrying the camera; absent: a free-flying camera."""

    base_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # p_WB [m], W = desired camera frame
    base_rotation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # exp. coords of R_WB [rad]
    initial_joints: list[float] | None = None  # q [rad], S1..W2, placing the camera at initial_camera; default: IK
    time_step: float = 0.025  # plant time step [s]; the control period should be a multiple of it
    joint_stiffness: float = 4000.0  # PD position gain of every joint [N m/rad]
    joint_damping: float = 400.0  # PD velocity gain of every joint [N m s/rad]


@dataclass
class Scenario:
    camera: CameraConfig = field(default_factory=CameraConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    initial_camera: InitialCameraConfig = field(default_factory=InitialCameraConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    robot: RobotConfig | None = None

    # Derived quantities, in the types the systems use.
    def points(self) -> np.ndarray:
        """Target points p_WP (n, 3) [m]."""
        return np.asarray(self.target.points, dtype=float).reshape(-1, 3)

    def K(self) -> np.ndarray:
        return np.asarray(self.camera.K, dtype=float)

    def K_hat(self) -> np.ndarray:
        return self.K() if self.camera.K_estimate is None else np.asarray(self.camera.K_estimate, dtype=float)

    def X_WC_initial(self) -> RigidTransform:
        return RigidTransform(rotation_from_exponential(self.initial_camera.rotation), self.initial_camera.position)

    def X_WB(self) -> RigidTransform:
        """The arm's base pose in the desired camera frame."""
        return RigidTransform(rotation_from_exponential(self.robot.base_rotation), self.robot.base_position)

    def bands(self) -> ImageBands:
        c = self.controller
        return ImageBands(self.camera.width, self.camera.height, c.inner_band, c.outer_band)

    def desired_pixels(self) -> np.ndarray:
        """The desired view (n, 2) [px], taken by the true camera at X_WC = identity."""
        return project(self.points(), RigidTransform(), self.K())[0]

    def assumed_pixel_noise(self) -> float:
        """The measurement noise [px] the estimator assumes."""
        c = self.controller
        return self.camera.pixel_noise if c.pixel_noise is None else c.pixel_noise

    def servo_spec(self) -> ServoSpec:
        c = self.controller
        g = c.gains
        K_hat = self.K_hat()
        squared = c.image_error == "mean_squared_norm"
        noise = self.assumed_pixel_noise()
        return ServoSpec(
            law=c.law,
            period=c.period,
            bands=self.bands(),
            K_hat=K_hat,
            m_desired=normalize(self.desired_pixels(), np.linalg.inv(K_hat)),
            depths_desired=self.points()[:, 2].copy(),
            gains=Gains(g.rotation, g.translation, g.backward, g.image),
            rotation_threshold=c.rotation_threshold,
            stop_threshold=max(c.stop_error, 2.0 * noise_image_error(K_hat, noise, squared)),
            squared_error=squared,
            pixel_noise=noise,
            hysteresis=c.hysteresis,
            dwell=c.dwell,
            max_retreat=c.max_retreat,
            terminal_error=c.terminal_error,
        )


def rotation_from_exponential(theta) -> RotationMatrix:
    """R = exp([theta]x) for exponential coordinates theta (3,) [rad]."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    return RotationMatrix(AngleAxis(angle, theta / angle)) if angle > 0.0 else RotationMatrix()


def load_scenario(path) -> Scenario:
    """Reads and checks a scenario file; raises ScenarioError naming the problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read scenario file: {e.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: cannot read scenario file: not UTF-8 text") from None
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        lines = ["expected a mapping of fields"] if isinstance(e, AssertionError) else str(e).strip().splitlines()
        lines = lines or [type(e).__name__]
        field_name = _first_bad_field(Scenario, _raw_yaml(text))
        where = f"{field_name}: " if field_name else ""
        raise ScenarioError(f"{path}: invalid scenario: {where}{lines[0]}") from None
    try:
        check_scenario(scenario)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
    return scenario


def _raw_yaml(text: str):
    try:
        return yaml_load(data=text)
    except Exception:  # the typed loader's message already says what is wrong
        return None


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
        if dataclasses.is_dataclass(f.type):
            found = _first_bad_field(f.type, data[f.name], name + ".") if isinstance(data[f.name], dict) else name
        else:
            single = dataclasses.make_dataclass("Field", [(f.name, f.type, field(default=None))])
            try:
                yaml_load_typed(schema=single, data=yaml_dump({f.name: data[f.name]}))
                found = None
            except Exception:
                found = name
        if found:
            return found
    return None


def _numbers(obj, name: str = ""):
    """(name, value) of every float in a scenario, e.g. ("target.points[0][2]", 1.0)."""
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _numbers(getattr(obj, f.name), f"{name}.{f.name}" if name else f.name)
    elif isinstance(obj, list):
        for i, item in enumerate(obj):
            yield from _numbers(item, f"{name}[{i}]")
    elif isinstance(obj, float):
        yield name, obj


def _check_intrinsics(name: str, K) -> None:
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ScenarioError(f"camera.{name} must be a 3x3 matrix, got shape {K.shape}")
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        raise ScenarioError(f"camera.{name} must have last row [0, 0, 1]")
    if abs(np.linalg.det(K)) < 1e-9 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ScenarioError(f"camera.{name} is singular or has a non-positive focal length")


def check_scenario(s: Scenario) -> None:
    """Raises ScenarioError for a scenario that cannot be simulated as the paper intends."""
    for name, value in _numbers(s):
        if not math.isfinite(value):
            raise ScenarioError(f"{name} is not a finite number ({value})")
    cam, ctl = s.camera, s.controller
    if cam.width <= 0 or cam.height <= 0:
        raise ScenarioError("camera.width and camera.height must be positive")
    _check_intrinsics("K", cam.K)
    if cam.K_estimate is not None:
        _check_intrinsics("K_estimate", cam.K_estimate)
    if cam.pixel_noise < 0:
        raise ScenarioError("camera.pixel_noise must be non-negative")
    for o in cam.occlusions:
        if not 0 <= o.start < o.end or any(not 0 <= i < len(s.target.points) for i in o.points):
            raise ScenarioError("camera.occlusions need 0 <= start < end and indices of target points")
    if len(s.initial_camera.rotation) != 3 or len(s.initial_camera.position) != 3:
        raise ScenarioError("initial_camera.rotation and initial_camera.position must have 3 entries")
    if ctl.law not in LAWS:
        raise ScenarioError(f"controller.law must be one of {', '.join(LAWS)}, got {ctl.law!r}")
    if ctl.image_error not in IMAGE_ERRORS:
        raise ScenarioError(f"controller.image_error must be one of {', '.join(IMAGE_ERRORS)}")
    for name in ("period", "inner_band", "outer_band", "rotation_threshold", "stop_error", "settle_time"):
        if getattr(ctl, name) <= 0:
            raise ScenarioError(f"controller.{name} must be positive, got {getattr(ctl, name)}")
    for name in ("pixel_noise", "hysteresis", "dwell", "max_retreat", "terminal_error"):
        if (getattr(ctl, name) or 0.0) < 0:
            raise ScenarioError(f"controller.{name} must be non-negative, got {getattr(ctl, name)}")
    for f in dataclasses.fields(GainsConfig):
        if getattr(ctl.gains, f.name) <= 0:
            raise ScenarioError(f"controller.gains.{f.name} must be positive")
    if 2 * (ctl.inner_band + ctl.outer_band) >= min(cam.width, cam.height):
        raise ScenarioError("controller.inner_band + outer_band leave no area A0 in the image")
    if s.simulation.duration <= 0:
        raise ScenarioError("simulation.duration must be positive")
    if s.simulation.seed < 0:
        raise ScenarioError("simulation.seed must be non-negative")
    if s.robot is not None:
        _check_robot(s.robot)
    _check_points(s)


def _check_robot(robot: RobotConfig) -> None:
    if len(robot.base_position) != 3 or len(robot.base_rotation) != 3:
        raise ScenarioError("robot.base_position and robot.base_rotation must have 3 entries")
    if robot.initial_joints is not None and len(robot.initial_joints) != 6:
        raise ScenarioError("robot.initial_joints must have 6 entries (S1 S2 E1 E2 W1 W2)")
    for name in ("time_step", "joint_stiffness", "joint_damping"):
        if getattr(robot, name) <= 0:
            raise ScenarioError(f"robot.{name} must be positive, got {getattr(robot, name)}")


def _check_points(s: Scenario) -> None:
    if any(len(p) != 3 for p in s.target.points):
        raise ScenarioError("every target point must have 3 coordinates [x, y, z]")
    p_WP = s.points()
    if len(p_WP) < 8:
        raise ScenarioError(f"target.points has {len(p_WP)} points; the 8-point algorithm needs at least 8")
    spread = np.linalg.svd(p_WP - p_WP.mean(axis=0), compute_uv=False)
    if spread[2] < 1e-6 * spread[0]:
        raise ScenarioError("target.points are coplanar (or collinear): the essential matrix is not determined")
    bands = s.bands()
    desired, depths = project(p_WP, RigidTransform(), s.K())
    if np.any(depths <= 0):
        raise ScenarioError("a target point is behind the desired camera (z <= 0)")
    if np.any(bands.distances(desired) < bands.inner + bands.outer):
        raise ScenarioError("the desired view is not inside A0 (assumption 2): a point lies in the bands")
    initial, depths = project(p_WP, s.X_WC_initial(), s.K())
    if np.any(depths <= 0):
        raise ScenarioError(f"target point {int(np.argmin(depths))} is behind the initial camera")
    if np.any(bands.distances(initial) < 0):
        raise ScenarioError(f"target point {int(np.argmin(bands.distances(initial)))} is outside the initial image")
    K_inv = np.linalg.inv(s.K())
    pose = estimate_relative_pose(normalize(initial, K_inv), normalize(desired, K_inv), s.K())
    if pose.status == EstimateStatus.DEGENERATE:
        raise ScenarioError(
            "target.points are degenerate for the 8-point algorithm (rank-deficient system, "
            "e.g. a symmetric cube): the pose is not determined"
        )


def first_tick_shift(s: Scenario) -> float:
    """Largest image shift [px] of any point over the first control period, for the
    twist of each law the controller could pick at the start (true depths)."""
    spec = s.servo_spec()
    p_WP, X_WC = s.points(), s.X_WC_initial()
    pixels, _ = project(p_WP, X_WC, s.K())
    visible = np.ones(len(p_WP), bool)
    _, twist, est = ServoCore(spec).step(pixels, visible)
    twists = [twist]
    if spec.law != "ibvs":
        twists += [
            pose_twist(mode, est.pose, est.image_error, spec.gains) for mode in (Mode.S1, Mode.S2R, Mode.S2T, Mode.S3)
        ]
    if spec.terminal_error > 0:
        m = normalize(pixels, spec.K_hat_inv)
        twists.append(ibvs_twist(m, spec.m_desired, spec.depths_desired, spec.gains.image))
    shifts = [
        np.max(np.linalg.norm(project(p_WP, integrate_body_twist(X_WC, w, spec.period), s.K())[0] - pixels, axis=1))
        for w in twists
    ]
    return float(max(shifts))


def assumption_1_warning(s: Scenario) -> str | None:
    """A warning when the gains break assumption 1 at the start, else None."""
    shift = first_tick_shift(s)
    if shift > s.controller.outer_band:
        return (
            f"gains may break assumption 1: the first tick can move a point {shift:.1f} px, "
            f"more than the outer band ({s.controller.outer_band:g} px)"
        )
    return None
