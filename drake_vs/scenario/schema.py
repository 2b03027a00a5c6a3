"""The scenario file's schema: dataclasses read by Drake's yaml_load_typed.

Plain data: the file's keys and their defaults, and no more. The world frame W is the
desired camera frame. Every length is in metres, every angle in radians, every image
quantity in pixels. What the data means in the systems' types is
`drake_vs.scenario.quantities`; loading and checking a scenario,
`drake_vs.scenario.checks`; what the servo is built from, `drake_vs.scenario.spec`.
"""

from dataclasses import dataclass, field, make_dataclass

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.sensors import CameraConfig as DrakeCameraConfig

from drake_vs.core.laws import LAWS

IMAGE_ERRORS = ("mean_norm", "mean_squared_norm")
# controller.terminal_error `auto` with a noisy camera: about 6 px of mean image error at
# f = 320 px, where IBVS inside A0 settles what the noise leaves of the estimate.
AUTO_TERMINAL_ERROR = 0.02
DEFAULT_FRAME_TIMEOUT_TICKS = 10
MEASUREMENTS = ("analytic", "rendered")
SPEEDS = ("paper", "fastest")
# controller.max_acceleration's default [rad/s^2, m/s^2]: a switch of Table I blends over
# a few ticks (0.1 s for the paper's largest rotation, 0.25 rad/s), not in one.
DEFAULT_MAX_ACCELERATION = (2.0, 1.0)
PAPER_K = [[320.0, 0.0, 160.0], [0.0, 200.0, 100.0], [0.0, 0.0, 1.0]]


@dataclass
class OcclusionConfig:
    """Points hidden from the measurement over [start, end)."""

    start: float = 0.0  # when they vanish [s]
    end: float = 0.0  # when they return [s]
    points: list[int] = field(default_factory=list)  # indices of the target points hidden over [start, end)


@dataclass
class CameraConfig:
    """The camera: its image, its true intrinsics, its noise and its chain to the controller."""

    width: int = 320  # image width [px]
    height: int = 200  # image height [px]
    K: list[list[float]] = field(default_factory=lambda: [row[:] for row in PAPER_K])  # true intrinsics [px]
    K_estimate: list[list[float]] | None = None  # the intrinsics the controller believes, K_hat [px]; default K
    pixel_noise: float = 0.0  # standard deviation of Gaussian pixel noise [px] (analytic only)
    occlusions: list[OcclusionConfig] = field(default_factory=list)  # points missing from the measurement (analytic)
    # analytic: the exact projection of the points; rendered: the points found, as
    # coloured markers, in the images Drake renders of the scene (robot included).
    measurement: str = "analytic"
    # The rendered camera as Drake's CameraConfig (renderer, background, clipping), as
    # examples/hardware_sim nests it; its image size and intrinsics are width, height and K.
    render: DrakeCameraConfig | None = None
    marker_radius: float = 0.01  # the markers' radius [m] (rendered)
    # The chain from exposure to controller (drake_vs.systems.camera_chain), for either
    # measurement, seeded by simulation.seed:
    latency: float = 0.0  # from a frame's exposure to its arrival [s]; a multiple of controller.period
    frame_drop: float = 0.0  # probability that a frame never arrives, in [0, 1)
    # Probability, per point and frame, that the detector reports a wrong match for it: a
    # pixel drawn uniformly in the image (the point counted as seen), in [0, 1).
    outliers: float = 0.0


@dataclass
class TargetConfig:
    """The target: the points the camera sees."""

    points: list[list[float]] = field(default_factory=list)  # (n, 3) [m], desired camera frame


@dataclass
class InitialCameraConfig:
    """The camera's start X_WC."""

    rotation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # exp. coords of R_WC [rad]
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # p_WC [m]


@dataclass
class GainsConfig:
    """The laws' gains."""

    rotation: float = 0.1  # lambda_r [1/s]
    translation: float = 0.1  # lambda_t [m/s per unit image error]
    backward: float = 0.1  # lambda_b [m/s per unit image error]
    image: float = 0.1  # IBVS gain [1/s]


@dataclass
class CbfConfig:
    """The safety filter of the CBF laws (drake_vs.core.barrier)."""

    margin: float = 5.0  # every point is kept this far inside the image [px]; as the outer band, >= one tick's motion
    # Barrier rate: dh/dt >= -alpha h [1/s], alpha * period <= 1. At the fastest image speed
    # assumption 1 allows (the outer band in a tick, 100 px/s), 10 /s slows a point from 10 px
    # beyond the margin on: the width of A1 + A2, where Table I acts.
    alpha: float = 10.0
    # The rows hold for every depth in [min Z* / depth_ratio, max Z* * depth_ratio], Z* the
    # desired depths [m] (the true depths are not measured).
    depth_ratio: float = 3.0


@dataclass
class ControllerKeys:
    """The controller's keys common to every law (and the switching law's own, as in the
    paper's scenarios); ControllerConfig adds a section per law with parameters."""

    # A name of drake_vs.core.laws.LAWS (switching, pbvs, ibvs, cbf: pbvs filtered,
    # cbf_ibvs, ...), or cbf_NAME: the law NAME through the CBF safety filter.
    law: str = "switching"
    # A law of one's own: a Python file (relative to the scenario file) that defines LAW,
    # a drake_vs.core.laws.Law, which controller.law names; its parameters are
    # law_parameters, numbers by the names of its config's fields.
    law_file: str | None = None
    law_parameters: dict[str, float] = field(default_factory=dict)  # the parameters of a law of one's own, by name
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
    pixel_noise: float | None = (
        None  # the noise the estimator assumes [px]; default camera.pixel_noise (rendered: 0.15)
    )
    hysteresis: float = 2.0  # a state of Table I is left only once the points are this far past a band edge [px]
    dwell: float = 0.5  # shortest time in a state of Table I before a switch that restricts no more [s]
    max_retreat: float = 5.0  # longest backward motion waiting for a point that left the image [s]
    # Below this image error, with every point in A0, finish with IBVS; 0: never; auto:
    # AUTO_TERMINAL_ERROR (0.02) where the assumed pixel noise is above zero (a real camera), else 0.
    terminal_error: float | str = "auto"
    # The delay [s] the controller assumes from a frame's exposure to its arrival, and
    # brings the frame forward over; a multiple of the period; default camera.latency.
    latency: float | None = None
    # Longest the controller goes on from its prediction without a new frame, then HOLD [s];
    # default: DEFAULT_FRAME_TIMEOUT_TICKS periods (0.5 s at 50 ms).
    frame_timeout: float | None = None
    cbf: CbfConfig | None = None  # the CBF laws' filter; default CbfConfig()
    # [rad/s^2, m/s^2]: the commanded twist's rotation and translation change by at most
    # this much per second, so that a switch blends over a few ticks; null: no bound.
    max_acceleration: list[float] | None = field(default_factory=lambda: list(DEFAULT_MAX_ACCELERATION))
    # The budget of every law's twist, [rad/s, m/s]: |omega| and |v| at most this, the
    # whole twist scaled (its direction kept); default: no bound (vpc's plan: [0.2, 0.1]).
    max_twist: list[float] | None = None
    # paper: the law's own twist, slowed only by the guard and the budget; fastest: the
    # law's twist scaled, at each tick, by the largest factor the guard and the budget
    # allow, with no tick covering more than a fifth of the image error left (core.speed;
    # it needs max_twist: far from the target, the image barely moves at any speed).
    speed: str = "paper"
    # Assumption 1 enforced on every twist: scaled so that no point in view moves more
    # than the outer band (less three standard deviations of the assumed pixel noise and
    # 0.1 px) from the exposure of the frame acted on to the end of the tick; false: the
    # law's twist as it is (a study of the guard's effect).
    guard: bool = True


# controller.<name>: the parameters of each registered law that has some (Law.config);
# absent: its defaults.
ControllerConfig = make_dataclass(
    "ControllerConfig",
    [(law.name, law.config | None, field(default=None)) for law in LAWS.values() if law.config and not law.filters],
    bases=(ControllerKeys,),
)
ControllerConfig.__module__ = __name__
ControllerConfig.__doc__ = "The controller: its law, period, Table I's bands and thresholds, gains, each law's section."


@dataclass
class SimulationConfig:
    """The run: how long, and its seed."""

    duration: float = 120.0  # simulated time [s]
    seed: int = 0  # seed of the pixel noise


def default_plant_config() -> MultibodyPlantConfig:
    """The arm's plant: a 25 ms discrete step, the control period a multiple of it, SAP contact."""
    return MultibodyPlantConfig(time_step=0.025, discrete_contact_approximation="sap")


# The package of the shipped robot models, and the PA10-like arm in it (which the
# earlier form of the robot section always meant).
SHIPPED_MODELS = "drake_vs_models"
PA10_URL = f"package://{SHIPPED_MODELS}/pa10/pa10.urdf"
STANDARD_GRAVITY = 9.81  # m/s^2
# Gravity in W for a desired camera that looks horizontally: along the image's +y (down).
DEFAULT_GRAVITY = (0.0, STANDARD_GRAVITY, 0.0)


@dataclass
class HandEyeErrorConfig:
    """How far the camera's true mount is from the one the robot's model gives it:
    X_MC_true = X_MC_model * X_error, in the model's camera frame C."""

    translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # p [m], in C
    rotation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # exp. coords [rad], in C


@dataclass
class RobotConfig:
    """The robot carrying the camera, described as Drake describes robots; absent: a
    free-flying camera.

    The plant's world frame is W, the desired camera frame. `directives` (Drake's model
    directives: add_model, add_weld, add_frame, ...) build the scene, and
    `model_instance` names the model the servo moves: every joint of it actuated, and
    no other model with degrees of freedom. `camera_frame` is the camera's frame C on
    that model (+z the optical axis, +x and +y the image axes): a frame of the model
    (``camera``, or scoped, ``pa10::camera``), or one that add_frame mounts on it.
    """

    directives: list[ModelDirective] = field(default_factory=list)  # the scene: add_model, add_weld, add_frame...
    # package.xml files (paths relative to the scenario file) for the package:// URLs of
    # one's own models; package://drake_vs_models/ holds the shipped ones.
    packages: list[str] = field(default_factory=list)
    model_instance: str | None = None  # default: the one model that add_model adds
    camera_frame: str = "camera"  # the camera's frame C on the model, as above
    gravity: list[float] = field(default_factory=lambda: list(DEFAULT_GRAVITY))  # in W [m/s^2]
    initial_joints: list[float] | None = None  # q [rad], placing the camera at initial_camera; default: IK
    plant: MultibodyPlantConfig = field(default_factory=default_plant_config)  # Drake's plant config
    joint_stiffness: float = 4000.0  # PD position gain of every joint [N m/rad]
    joint_damping: float = 400.0  # PD velocity gain of every joint [N m s/rad]
    # The camera's true mount, off the model's camera_frame (which the start's IK and the
    # differential IK use); default: calibrated exactly.
    hand_eye_error: HandEyeErrorConfig | None = None
    # The earlier form, which checks.load_scenario turns into directives: the PA10-like
    # arm with its base B at p_WB [m] and R_WB (exponential coordinates [rad]), +z up;
    # and robot.time_step, now robot.plant.time_step.
    base_position: list[float] | None = None  # p_WB [m] of the earlier form
    base_rotation: list[float] | None = None  # R_WB of the earlier form, exponential coordinates [rad]
    time_step: float | None = None  # the earlier robot.time_step [s]


@dataclass
class Scenario:
    """A scenario file: what drake-vs-simulate runs."""

    camera: CameraConfig = field(default_factory=CameraConfig)  # the camera
    target: TargetConfig = field(default_factory=TargetConfig)  # the target's points
    initial_camera: InitialCameraConfig = field(default_factory=InitialCameraConfig)  # the start X_WC
    controller: ControllerConfig = field(default_factory=ControllerConfig)  # the servo
    simulation: SimulationConfig = field(default_factory=SimulationConfig)  # the run
    robot: RobotConfig | None = None  # the arm that carries the camera; absent: a free-flying camera

    def __reduce__(self):
        """Pickled (for process pools and Dask) and copied as its YAML: Drake's configs
        nested in it (CameraConfig, model directives) do not pickle."""
        return scenario_from_yaml, (yaml_dump_typed(self),)


def scenario_from_yaml(text: str) -> Scenario:
    """A Scenario from the YAML that yaml_dump_typed wrote of one (Scenario.__reduce__)."""
    return yaml_load_typed(schema=Scenario, data=text)
