"""Monte Carlo sweeps: random feasible starts, perturbations, and each law on the same draws.

A sweep file names a base scenario and the dimensions to sweep. Every trial is the base
scenario with one sampled start, one value of each perturbation and one law, simulated
through the same diagram as the simulate script. Trial k of seed s always draws the same
start and perturbations, whichever process or machine runs it.
"""

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import itertools
import json
import math
import os
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.carriers.renderer import check_renderer
from drake_vs.core.laws import NAMES
from drake_vs.core.laws.partitioned import PartitionedConfig
from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.diagram import simulate
from drake_vs.policy import POLICY, load_policy, policy_file, policy_reference, run_policy
from drake_vs.results.report import write_report
from drake_vs.results.summary import summarize
from drake_vs.results.table import (
    DIMENSIONS,
    GUARD_COLUMNS,
    MOTION_COLUMNS,
    GrowingTable,
    check_row,
    read_table,
    row_key,
)
from drake_vs.results.writing import write_file_atomically
from drake_vs.scenario.checks import (
    MAX_HAND_EYE_ROTATION,
    MAX_HAND_EYE_TRANSLATION,
    ScenarioError,
    check_magnitudes,
    check_run_length,
    check_scenario,
    load_scenario,
    out_of_view,
)
from drake_vs.scenario.files import check_unquoted_numbers, parse_yaml, read_text, regular_file
from drake_vs.scenario.quantities import hand_eye_transform, target_points, true_intrinsics
from drake_vs.scenario.schema import (
    SPEEDS,
    HandEyeErrorConfig,
    InitialCameraConfig,
    OcclusionConfig,
    Scenario,
    scenario_from_yaml,
)

MAX_DRAWS = 10_000  # rejection-sampling attempts per start
MAX_TRIALS = 1_000_000  # random starts in one sweep
MAX_GAIN_SCALE = 1000.0  # a law's gains times at most this (law_speeds)


@dataclass
class StartConfig:
    """How a random start is drawn."""

    max_angle_deg: float = 180.0  # rotation angle of R_WC, uniform in [0, max] about a uniform axis [deg]
    distance: list[float] = field(default_factory=lambda: [0.5, 2.0])  # camera to target centroid [m], uniform
    lateral: float = 0.1  # optical axis passes within lateral times the distance of the centroid [fraction]


@dataclass
class BudgetConfig:
    """One actuation budget for every law (controller.max_twist and max_acceleration)."""

    max_twist: list[float] = field(default_factory=lambda: [0.2, 0.1])  # |omega| [rad/s], |v| [m/s]
    max_acceleration: list[float] | None = None  # [rad/s^2, m/s^2]; None: the base's


@dataclass
class LawSpeedConfig:
    """How fast a law runs: its controller.speed, and a factor on every gain it has."""

    speed: str = "paper"  # controller.speed: paper | fastest
    gain_scale: float = 1.0  # controller.gains (and the partitioned law's own gains) times this


@dataclass
class FeatureLossConfig:
    """When the lost_points are hidden."""

    start: float = 5.0  # from [s]
    duration: float = 3.0  # for [s]


@dataclass
class SweepConfig:
    base: str = "example2.yaml"  # base scenario, relative to the sweep file
    trials: int = 100  # random starts
    seed: int = 0  # of the starts and the perturbations: trial k of seed s is the same on any worker
    laws: list[str] = field(default_factory=lambda: list(NAMES))  # run on every start: names, cbf_NAME, one's own
    duration: float | None = None  # override the base scenario's [s]
    stop_error: float | None = None  # override the base scenario's
    settle_time: float = 2.0  # overrides controller.settle_time: a trial ends once converged this long [s]
    start: StartConfig = field(default_factory=StartConfig)  # how a random start is drawn
    # Fixed starts in place of random ones: start k is starts[k] (X_WC, as a scenario's
    # initial_camera), and trials must be their number. Each
    # is checked as a random draw is (in view, reached by the robot with room).
    starts: list[InitialCameraConfig] | None = None
    # A policy scored as the law named `policy` (drake_vs.policy): "module:callable", or
    # "file.py:callable" relative to the sweep file; it maps an observation to a camera twist.
    policy: str = ""
    # Sweep dimensions: every combination of these values is run for every start and law.
    # Every other setting of the base scenario is kept: a dimension left out is the base's.
    # The dimensions (results.table.DIMENSIONS), in the order of the table's columns.
    intrinsics_error: list[float] = field(default_factory=lambda: [0.0])  # K_hat off by up to +-X [fraction]
    pixel_noise: list[float] | None = None  # [px]; default: the base's camera.pixel_noise
    lost_points: list[int] = field(default_factory=lambda: [0])  # points hidden during feature_loss, beside the base's
    latency: list[float] | None = None  # camera.latency [s]; default: the base's
    frame_drop: list[float] | None = None  # camera.frame_drop; default: the base's
    outliers: list[float] | None = None  # camera.outliers; default: the base's
    # Scenario files (relative to the sweep file) whose robot section each start is run
    # on in turn, the base's all else; default: the base's own carrier. A start must be
    # one the robot reaches with room (carriers.arm.reaches_with_room).
    robots: list[str] | None = None
    # The camera mount's calibration error [deg]: the true camera turned this much about
    # a random axis, and moved hand_eye_translation_per_deg times it along a random
    # direction, off the robot's model (robot.hand_eye_error); each start draws its own.
    hand_eye_error: list[float] = field(default_factory=lambda: [0.0])
    hand_eye_translation_per_deg: float = 0.005  # [m/deg]: 1 deg with 5 mm, 3 deg with 15 mm
    feature_loss: FeatureLossConfig = field(default_factory=FeatureLossConfig)  # when lost_points are hidden
    # One actuation budget laid over the base's controller for every law; None: the base's.
    budget: BudgetConfig | None = None
    # Each law's speed (drake-vs-benchmark --tune chooses them), by name; a law not listed
    # runs as the base says.
    law_speeds: dict[str, LawSpeedConfig] = field(default_factory=dict)


# The dimensions a sweep leaves out hold the base scenario's value: camera.NAME.
FROM_BASE = ("pixel_noise", "latency", "frame_drop", "outliers")


@dataclass(frozen=True)
class Trial:
    """One row of a sweep: a start index, a law and a value of each dimension
    (DIMENSIONS), in the order of the table's columns."""

    index: int
    law: str
    intrinsics_error: float = 0.0
    pixel_noise: float = 0.0
    lost_points: int = 0
    latency: float = 0.0
    frame_drop: float = 0.0
    outliers: float = 0.0
    robot: str = ""  # one of the sweep's robots; empty: the base's carrier
    hand_eye_error: float = 0.0  # deg

    @property
    def key(self) -> tuple:
        """(index, law, the dimensions' values): results.table.row_key of its row."""
        return (self.index, self.law, *(getattr(self, name) for name in DIMENSIONS))


def load_sweep(path, text: str | None = None) -> tuple[SweepConfig, dict[str, Scenario]]:
    """Reads a sweep file (or its text, as it would be at path) and its base scenario;
    raises ScenarioError naming the problem.
    The sweep is returned with every dimension given (a dimension it leaves out holds
    the base's value), as it is run and recorded, and its bases: {robot: the base
    scenario with that robot} for each of sweep.robots, or {"": the base}."""
    path = Path(path)
    text = read_text(path, "sweep file") if text is None else text
    check_unquoted_numbers(path, SweepConfig, parse_yaml(path, text))
    try:
        sweep = yaml_load_typed(schema=SweepConfig, data=text)
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        raise ScenarioError(
            f"{path}: invalid sweep: {(str(e).strip().splitlines() or [type(e).__name__])[0]}"
        ) from None
    try:  # the base's values, where the sweep has none, are checked with the base
        _check_sweep_values(dataclasses.replace(sweep, **{name: getattr(sweep, name) or [0.0] for name in FROM_BASE}))
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
    if sweep.policy or POLICY in sweep.laws:
        _check_policy(path, sweep)
    base = load_scenario(path.parent / sweep.base)
    with_base_values(sweep, base)
    bases = {"": base} if sweep.robots is None else {name: _with_robot(path, base, name) for name in sweep.robots}
    if max(sweep.hand_eye_error) > 0 and any(b.robot is None for b in bases.values()):
        raise ScenarioError(f"{path}: hand_eye_error needs an arm (a base or robots with a robot section)")
    if base.camera.measurement == "rendered":
        try:
            check_renderer(base)  # once here, not in every worker
        except ScenarioError as e:
            raise ScenarioError(f"{path}: the base scenario: {e}") from None
    if max(sweep.lost_points) > len(target_points(base)):
        raise ScenarioError(f"{path}: lost_points exceeds the number of target points")
    for index in range(len(sweep.starts or ())):  # every fixed start, before any worker starts
        for name, base_of_robot in bases.items():
            try:
                sample_start(base_of_robot, sweep, index)
            except ScenarioError as e:
                raise ScenarioError(f"{path}: {e}{' on ' + name if name else ''}") from None
    # Every law and dimension value on the first start: what the overrides make of the
    # base scenario is checked here, before any worker starts.
    for trial in trials(sweep, limit=1):
        try:
            scenario = trial_scenario(bases[trial.robot], sweep, trial)
            check_run_length(scenario)
        except ScenarioError as e:
            raise ScenarioError(f"{path}: trial {trial.index} ({trial.law}): {e}") from None
    return sweep, bases


def _check_policy(path: Path, sweep: SweepConfig) -> None:
    """A sweep's policy and its law named policy go together, and the policy loads; its
    file (file.py:callable) is made absolute, so that a worker finds it."""
    if not sweep.policy or POLICY not in sweep.laws:
        raise ScenarioError(f"{path}: a policy is scored as the law {POLICY!r}: give both policy and that law")
    sweep.policy = policy_reference(sweep.policy, path.parent)
    try:
        load_policy(sweep.policy)
    except ValueError as e:
        raise ScenarioError(f"{path}: policy: {e}") from None


def _with_robot(path: Path, base: Scenario, name: str) -> Scenario:
    """The base scenario with the robot section of the scenario file `name` (relative to
    the sweep file at path)."""
    if not name or "," in name or any(ord(c) < 32 or c == '"' for c in name):
        raise ScenarioError(f"{path}: robots lists {name!r}, which is not a scenario file's name")
    robot = load_scenario(path.parent / name).robot
    if robot is None:
        raise ScenarioError(f"{path}: robots lists {name}, which has no robot section")
    return dataclasses.replace(base, robot=robot)


def _check_sweep_values(sweep: SweepConfig) -> None:
    check_magnitudes(sweep)
    if not 1 <= sweep.trials <= MAX_TRIALS:
        raise ScenarioError(f"trials must be in 1..{MAX_TRIALS:,}")
    if any(not isinstance(law, str) or not law.isidentifier() for law in sweep.laws):
        # each law is checked against what the base scenario knows (a law of one's own
        # too) with the first start, below
        raise ScenarioError(f"laws are names among {', '.join(NAMES)} (or cbf_NAME, or a law of one's own)")
    if sweep.seed < 0:
        raise ScenarioError(f"seed must be non-negative, got {sweep.seed}")
    for name in ("laws", *(d for d in DIMENSIONS if d != "robot")):
        values = getattr(sweep, name)
        if not values:
            raise ScenarioError(f"{name} needs at least one value")
        if len(set(values)) != len(values):
            raise ScenarioError(f"{name} lists a value twice: {values}")
        if name != "laws" and min(values) < 0:
            raise ScenarioError(f"{name} must be non-negative (perturbations), got {values}")
    if sweep.starts is not None and len(sweep.starts) != sweep.trials:
        raise ScenarioError(f"trials must be the number of starts ({len(sweep.starts)}), got {sweep.trials}")
    for k, start in enumerate(sweep.starts or ()):
        if len(start.rotation) != 3 or len(start.position) != 3:
            raise ScenarioError(f"starts[{k}] needs a rotation and a position of 3 numbers each")
    if len(sweep.start.distance) != 2:
        raise ScenarioError("start.distance must be [low, high]")
    low, high = sweep.start.distance
    if not 0 < low <= high or not 0 < sweep.start.max_angle_deg <= 180 or sweep.start.lateral < 0:
        raise ScenarioError("start.distance must be 0 < low <= high, start.max_angle_deg in (0, 180], lateral >= 0")
    if max(sweep.intrinsics_error) >= 1:
        raise ScenarioError("intrinsics_error is a fraction of K and must be below 1")
    budget = sweep.budget
    if budget is not None and (len(budget.max_twist) != 2 or not min(budget.max_twist) > 0):
        raise ScenarioError(f"budget.max_twist must be [rad/s, m/s], both positive, got {budget.max_twist}")
    if budget is not None and budget.max_acceleration is not None:
        if len(budget.max_acceleration) != 2 or not min(budget.max_acceleration) > 0:
            raise ScenarioError(
                f"budget.max_acceleration must be [rad/s^2, m/s^2], both positive, got {budget.max_acceleration}"
            )
    for law, speed in sweep.law_speeds.items():
        if law not in sweep.laws:
            raise ScenarioError(f"law_speeds names {law!r}, which laws does not list")
        if speed.speed not in SPEEDS or not 0 < speed.gain_scale <= MAX_GAIN_SCALE:
            raise ScenarioError(
                f"law_speeds.{law}: speed must be one of {', '.join(SPEEDS)} and gain_scale in (0, {MAX_GAIN_SCALE:g}]"
            )
    if sweep.robots is not None and (not sweep.robots or len(set(sweep.robots)) != len(sweep.robots)):
        raise ScenarioError(f"robots needs at least one scenario file, each once, got {sweep.robots}")
    worst = math.radians(max(sweep.hand_eye_error)), max(sweep.hand_eye_error) * sweep.hand_eye_translation_per_deg
    if (
        sweep.hand_eye_translation_per_deg < 0
        or worst[0] > MAX_HAND_EYE_ROTATION
        or worst[1] > MAX_HAND_EYE_TRANSLATION
    ):
        raise ScenarioError(
            f"hand_eye_error reaches {math.degrees(worst[0]):g} deg and {worst[1]:g} m; a calibrated mount is off "
            f"by at most {math.degrees(MAX_HAND_EYE_ROTATION):.0f} deg and {MAX_HAND_EYE_TRANSLATION:g} m"
        )
    if sweep.duration is not None and sweep.duration <= 0:
        raise ScenarioError(f"duration must be positive, got {sweep.duration}")
    if sweep.stop_error is not None and sweep.stop_error <= 0:
        raise ScenarioError(f"stop_error must be positive, got {sweep.stop_error}")
    if sweep.settle_time < 0:
        raise ScenarioError(f"settle_time must be non-negative, got {sweep.settle_time}")
    if sweep.feature_loss.start < 0 or sweep.feature_loss.duration <= 0:
        raise ScenarioError("feature_loss needs start >= 0 and duration > 0")


def dimension_values(sweep: SweepConfig, name: str) -> list:
    """The values the sweep runs of a dimension (results.table.DIMENSIONS)."""
    if name == "robot":
        return sweep.robots or [""]
    return getattr(sweep, name)


def trials(sweep: SweepConfig, limit: int | None = None) -> list[Trial]:
    """Every trial of the sweep (the first `limit` starts only, if given), in a fixed order."""
    starts = range(min(sweep.trials, limit) if limit else sweep.trials)
    grid = itertools.product(starts, *(dimension_values(sweep, name) for name in DIMENSIONS), sweep.laws)
    return [Trial(k, law, *values) for k, *values, law in grid]


def with_base_values(sweep: SweepConfig, base: Scenario) -> SweepConfig:
    """The sweep with the dimensions it leaves out (FROM_BASE) set to the base's value."""
    for name in FROM_BASE:
        if getattr(sweep, name) is None:
            setattr(sweep, name, [getattr(base.camera, name)])
    return sweep


def sample_start(base: Scenario, sweep: SweepConfig, index: int) -> RigidTransform:
    """The start X_WC of trial `index`: the sweep's fixed start, or a random rotation and
    distance, accepted only when every point is in front of the camera and inside the
    image (the true camera's too, at each of the sweep's hand-eye errors), and, with a
    robot, when the robot reaches it with room to move (MAX_REACH_DRAWS of them at
    most). A fixed start that is not so is a ScenarioError."""
    rng = np.random.default_rng([sweep.seed, index])
    centroid = target_points(base).mean(axis=0)
    errors = (_trial_hand_eye(base, sweep, index, size) for size in sweep.hand_eye_error)
    mounts = [RigidTransform() if error is None else hand_eye_transform(error) for error in errors]
    reaches = reach_check(base) if base.robot is not None else None
    if sweep.starts is not None:
        start = sweep.starts[index]
        X_WC = RigidTransform(rotation_from_exponential(start.rotation), start.position)
        problem = _out_of_view(base, X_WC, mounts)
        if problem is not None:
            raise ScenarioError(f"start {index}: {problem}")
        if reaches is not None and not reaches(X_WC):
            raise ScenarioError(f"start {index}: the robot does not reach it with room to move")
        return X_WC
    tried = 0
    for _ in range(MAX_DRAWS):
        axis = rng.normal(size=3)
        angle = math.radians(sweep.start.max_angle_deg) * rng.uniform()
        R_WC = RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis)))
        distance = rng.uniform(*sweep.start.distance)
        offset = sweep.start.lateral * distance * rng.uniform(-1, 1, 2)
        p_WC = centroid - R_WC @ np.array([offset[0], offset[1], distance])
        X_WC = RigidTransform(R_WC, p_WC)
        if _out_of_view(base, X_WC, mounts) is not None:
            continue
        if reaches is None or reaches(X_WC):
            return X_WC
        tried += 1
        if tried == MAX_REACH_DRAWS:
            break
    raise ScenarioError(f"no feasible start found for trial {index} in {MAX_DRAWS} draws")


MAX_REACH_DRAWS = 200  # starts in view that the robot is asked to reach, per trial


def _out_of_view(base: Scenario, X_WC: RigidTransform, mounts: list[RigidTransform]) -> str | None:
    """The first point the camera at X_WC on any of the mounts X_CT does not see
    (scenario.checks.out_of_view, as a scenario's start is checked); None: they all see all."""
    problems = (out_of_view(base, X_WC @ X_CT) for X_CT in mounts)
    return next((problem for problem in problems if problem is not None), None)


def reach_check(base: Scenario):
    """reaches(X_WC): whether the base's robot places its camera at X_WC with room to move
    (carriers.arm.reaches_with_room)."""
    from drake_vs.carriers.arm import make_arm_plant, reaches_with_room

    plant, _, robot = make_arm_plant(base)
    return lambda X_WC: reaches_with_room(plant, robot, X_WC, base.simulation.seed)


def _trial_hand_eye(base: Scenario, sweep: SweepConfig, index: int, size_deg: float) -> HandEyeErrorConfig | None:
    """The hand-eye error trial `index` runs at size_deg: drawn (_hand_eye), or at 0 the
    base robot's own (None: calibrated exactly, or no robot)."""
    if size_deg > 0:
        return _hand_eye(sweep, index, size_deg)
    return base.robot.hand_eye_error if base.robot is not None else None


def _hand_eye(sweep: SweepConfig, index: int, size_deg: float) -> HandEyeErrorConfig:
    """The hand-eye error of trial `index` at size_deg: a rotation of size_deg about the
    start's random axis, and a translation of hand_eye_translation_per_deg times it along
    its random direction (the start's own stream: every size, the same directions)."""
    rng = np.random.default_rng([sweep.seed, index, 2])
    axis, direction = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 3)))
    return HandEyeErrorConfig(
        translation=(size_deg * sweep.hand_eye_translation_per_deg * direction).tolist(),
        rotation=(math.radians(size_deg) * axis).tolist(),
    )


def law_controller(controller, budget: BudgetConfig | None, speed: LawSpeedConfig | None):
    """A scenario's controller section with the budget laid over it (None: as it is) and
    a law's speed: controller.speed, and every gain times gain_scale (the laws' common
    gains, and the partitioned law's own)."""
    changes = {}
    if budget is not None:
        changes["max_twist"] = list(budget.max_twist)
        if budget.max_acceleration is not None:
            changes["max_acceleration"] = list(budget.max_acceleration)
    if speed is not None:
        k = speed.gain_scale
        gains = controller.gains
        changes["speed"] = speed.speed
        changes["gains"] = dataclasses.replace(
            gains, **{f.name: k * getattr(gains, f.name) for f in dataclasses.fields(gains)}
        )
        own = getattr(controller, "partitioned", None) or PartitionedConfig()
        changes["partitioned"] = dataclasses.replace(
            own, rotation_gain=k * own.rotation_gain, depth_gain=k * own.depth_gain
        )
    return dataclasses.replace(controller, **changes)


def trial_scenario(base: Scenario, sweep: SweepConfig, trial: Trial) -> Scenario:
    """The base scenario with the trial's start, law and perturbations; its noise seed
    drawn from the base's, the sweep's and the trial's; all else the base's."""
    rng = np.random.default_rng([sweep.seed, trial.index, 1])  # the perturbations' own stream
    X_WC = sample_start(base, sweep, trial.index)
    angle_axis = X_WC.rotation().ToAngleAxis()
    K_hat = true_intrinsics(base).copy()
    K_hat[[0, 1, 0, 1], [0, 1, 2, 2]] *= 1.0 + trial.intrinsics_error * rng.uniform(-1, 1, 4)
    lost = rng.choice(len(target_points(base)), size=trial.lost_points, replace=False).tolist()
    loss = sweep.feature_loss
    camera = dataclasses.replace(
        base.camera,
        K_estimate=K_hat.tolist() if trial.intrinsics_error > 0 else base.camera.K_estimate,
        **{name: getattr(trial, name) for name in FROM_BASE},
        occlusions=base.camera.occlusions
        + ([OcclusionConfig(loss.start, loss.start + loss.duration, lost)] if lost else []),
    )
    controller = law_controller(
        dataclasses.replace(
            base.controller,
            law=trial.law,
            stop_error=sweep.stop_error if sweep.stop_error is not None else base.controller.stop_error,
            settle_time=sweep.settle_time,
        ),
        sweep.budget,
        sweep.law_speeds.get(trial.law),
    )
    simulation = dataclasses.replace(
        base.simulation,
        duration=sweep.duration if sweep.duration is not None else base.simulation.duration,
        seed=(base.simulation.seed * 1_000_003 + sweep.seed) * 1_000_003 + trial.index,
    )
    robot = base.robot
    if robot is not None:
        error = _trial_hand_eye(base, sweep, trial.index, trial.hand_eye_error)
        robot = dataclasses.replace(robot, hand_eye_error=error)
    scenario = dataclasses.replace(
        base,
        camera=camera,
        controller=controller,
        simulation=simulation,
        robot=robot,
        initial_camera=dataclasses.replace(
            base.initial_camera,
            rotation=(angle_axis.angle() * angle_axis.axis()).tolist(),
            position=X_WC.translation().tolist(),
        ),
    )
    check_scenario(scenario)
    return scenario


def run_trial(base: Scenario, sweep: SweepConfig, trial: Trial) -> dict:
    """Simulates one trial and returns its row (see COLUMNS)."""
    scenario = trial_scenario(base, sweep, trial)
    if trial.law == POLICY:
        trajectory = run_policy(scenario, load_policy(sweep.policy))
    else:
        trajectory = simulate(scenario, until_settled=True)
    summary = summarize(trajectory, scenario)
    centroid = target_points(scenario).mean(axis=0)
    straight = summary["straight_line_length"]
    return {
        "trial": trial.index,
        "law": trial.law,
        **{name: getattr(trial, name) for name in DIMENSIONS},
        "start_angle_deg": math.degrees(float(np.linalg.norm(scenario.initial_camera.rotation))),
        "start_distance": float(np.linalg.norm(np.asarray(scenario.initial_camera.position) - centroid)),
        "fov_kept": summary["fov_kept"],
        "converged": summary["converged"],
        "time_to_converge": summary["time_to_converge"],
        "min_margin_px": summary["min_margin_px"],
        "path_ratio": summary["path_length"] / straight if straight > 0 else math.nan,  # a pure rotation has none
        "max_distance_to_target": summary["max_distance_to_target"],
        "final_position_error": summary["final_position_error"],
        "final_rotation_error": summary["final_rotation_error"],
        "settled_image_error_px": summary["settled_image_error_px"],
        "switches": summary["switches"],
        "wrong_matches_accepted": summary["wrong_matches_accepted"],
        "max_frame_age": summary["max_frame_age"],
        **{f"ticks_{name}": count for name, count in summary["ticks"].items()},
        "robot_status": summary["robot_status"] or "",
        "peak_joint_speed": summary["peak_joint_speed"],
        "peak_joint_acceleration": summary["peak_joint_acceleration"],
        "path_room": summary["path_room"],
        **{name: summary[name] for name in (*MOTION_COLUMNS, *GUARD_COLUMNS)},
        "wall_time": summary["wall_time"],
    }


RESOLVED_SWEEP = "resolved_sweep.yaml"  # beside the table: the sweep it holds the trials of
LOCK = ".lock"


def resolved_sweep_text(sweep: SweepConfig, bases: dict[str, Scenario]) -> str:
    """The sweep as run: its settings, its bases' content (load_sweep; not file names
    but the robots' names) and the content hash of each user file its trials run
    (user_files). A table is resumed only by the sweep whose text this is."""
    text = "# sweep\n" + yaml_dump_typed(dataclasses.replace(sweep, base=""))
    if list(bases) == [""]:
        text += "# base\n" + yaml_dump_typed(bases[""])
    else:
        text += "".join(f"# base with robots: {name}\n" + yaml_dump_typed(b) for name, b in bases.items())
    return text + "".join(f"# file {file_digest(path)} {json.dumps(path)}\n" for path in user_files(sweep, bases))


def user_files(sweep: SweepConfig, bases: dict[str, Scenario]) -> list[str]:
    """The user's Python files that the trials run: the policy's and each base's
    controller.law_file."""
    files = {b.controller.law_file for b in bases.values() if b.controller.law_file}
    files.add(policy_file(sweep.policy) if sweep.policy else None)
    return sorted(str(file) for file in files if file)


def file_digest(path: str) -> str:
    """The SHA-256 of a file's content; ScenarioError if it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(regular_file(path, "a file the trials run"), "rb") as f:
            for chunk in iter(lambda: f.read(2**20), b""):
                digest.update(chunk)
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read a file the trials run: {e.strerror}") from None
    return digest.hexdigest()


def file_digests(resolved_text: str) -> dict[str, str]:
    """{path: SHA-256} of the user files a resolved sweep's text records."""
    found = {}
    for line in resolved_text.splitlines():
        if line.startswith("# file "):
            digest, _, path = line.removeprefix("# file ").partition(" ")
            with contextlib.suppress(ValueError):
                found[json.loads(path)] = digest
    return found


def _check_files(recorded: bytes, resolved_text: str, out_dir: Path) -> None:
    """ScenarioError naming a user file whose content is not the one the recorded sweep
    (its resolved_sweep.yaml) ran."""
    before = file_digests(recorded.decode(errors="replace"))
    for path, digest in file_digests(resolved_text).items():
        if before.get(path, digest) != digest:
            raise ScenarioError(
                f"{path} has changed since the sweep in {out_dir} started; restore it or use another --out"
            )


def _same_sweep(recorded: bytes, resolved_text: str) -> bool:
    """Whether a recorded resolved_sweep.yaml is this sweep's: the same text, or, written by
    an earlier version, the same once read with this version's schemas (a setting added
    since takes its default, which behaves as the earlier version did)."""
    if recorded == resolved_text.encode():
        return True
    try:
        sweep_text, _, base_text = recorded.decode().removeprefix("# sweep\n").partition("# base\n")
        sweep = yaml_load_typed(schema=SweepConfig, data=sweep_text)
        base = yaml_load_typed(schema=Scenario, data=base_text)
        return resolved_sweep_text(with_base_values(sweep, base), {"": base}) == resolved_text
    except Exception:  # anything that does not read as a sweep (or names a file gone) is another one
        return False


def check_sweep(sweep_path, out_dir, text: str | None = None) -> tuple[SweepConfig, dict[str, Scenario]]:
    """Every check of a sweep into out_dir that can fail before a trial runs: the sweep
    file (or its text) and the scenario of every law and dimension value (load_sweep), the output
    folder (check_sweep_folder) and its table (read strictly), and that the table is this
    sweep's. Raises ScenarioError naming the problem."""
    sweep, bases = load_sweep(sweep_path, text)
    out_dir = Path(out_dir)
    resolved_text = resolved_sweep_text(sweep, bases)
    check_sweep_folder(out_dir, resolved_text)
    table = out_dir / "results.csv"
    rows = read_table(table)
    resolved = out_dir / RESOLVED_SWEEP
    if table.exists():
        if not resolved.exists():
            raise ScenarioError(f"{table} has no {RESOLVED_SWEEP} beside it; use another --out")
        _check_files(resolved.read_bytes(), resolved_text, out_dir)
        if not _same_sweep(resolved.read_bytes(), resolved_text):
            raise ScenarioError(f"{table} holds another sweep's trials (see {resolved}); use another --out")
    for number, row in enumerate(rows, start=2):
        if _position(sweep, row_key(row)) is None:
            raise ScenarioError(f"{table} line {number}: a trial that is not in this sweep")
    return sweep, bases


REPORT_FIGURES = ("outcomes.png", "convergence_times.png")
REPORT_TITLE = "# Sweep report\n"  # the first line of every report.md a sweep writes


def check_sweep_folder(out_dir: Path, resolved_text: str) -> None:
    """Raises ScenarioError unless out_dir can take this sweep's files without a user's
    file being replaced: absent or empty, or an earlier sweep's folder (results.csv and
    resolved_sweep.yaml; check_sweep compares them) holding nothing but what a sweep
    writes: report.md (a sweep's report), figures/ with the report's figures, its lock,
    and the staging files of its writes. resolved_sweep.yaml alone, this sweep's, is one
    killed before its table was written."""
    if out_dir.is_symlink():
        raise ScenarioError(f"{out_dir} is a symbolic link; use another --out")
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise ScenarioError(f"{out_dir} exists and is not a folder")
    kinds = {"results.csv": "file", RESOLVED_SWEEP: "file", "report.md": "file", LOCK: "file", "figures": "folder"}
    for entry in sorted(out_dir.iterdir()):
        name = entry.name
        if _is_staging(name, kinds):
            continue
        if name not in kinds:
            raise ScenarioError(f"{out_dir} holds {name!r}, which is not a sweep's; use another --out")
        if entry.is_symlink():
            raise ScenarioError(f"{entry} is a symbolic link; use another --out")
        if entry.is_dir() if kinds[name] == "file" else not entry.is_dir():
            raise ScenarioError(f"{entry} is not a {kinds[name]} a sweep writes; use another --out")
    figures = out_dir / "figures"
    for entry in sorted(figures.iterdir()) if figures.is_dir() else ():
        if entry.name not in REPORT_FIGURES and not _is_staging(entry.name, REPORT_FIGURES):
            raise ScenarioError(
                f"{out_dir} holds {'figures/' + entry.name!r}, which is not a sweep's; use another --out"
            )
        if entry.is_symlink() or not entry.is_file():
            raise ScenarioError(
                f"{entry} is a symbolic link or not a file, not a figure a sweep writes; use another --out"
            )
    report = out_dir / "report.md"
    if report.is_file() and not _starts_with(report, REPORT_TITLE.encode()):
        raise ScenarioError(f"{report} is not a sweep's report; use another --out")
    if (out_dir / LOCK).is_file() and (out_dir / LOCK).stat().st_size:
        raise ScenarioError(f"{out_dir / LOCK} is not a sweep's lock (it holds data); use another --out")
    if not (out_dir / "results.csv").exists():
        resolved = out_dir / RESOLVED_SWEEP
        if resolved.is_file():
            _check_files(resolved.read_bytes(), resolved_text, out_dir)
        if resolved.is_file() and not _same_sweep(resolved.read_bytes(), resolved_text):
            raise ScenarioError(f"{resolved} is another sweep's, and there is no table beside it; use another --out")
        for name in ("report.md", "figures"):
            if (out_dir / name).exists():
                raise ScenarioError(
                    f"{out_dir} holds {name!r} but no results.csv: not a sweep's folder; use another --out"
                )


def _is_staging(name: str, names) -> bool:
    """Whether name is a staging file of one of names (results.writing)."""
    return any(name.startswith(f".{target}.staging-") for target in names)


def _starts_with(path: Path, prefix: bytes) -> bool:
    with open(regular_file(path, "file"), "rb") as f:
        return f.read(len(prefix)) == prefix


def _position(sweep: SweepConfig, key: tuple):
    """Where a trial key sorts in the sweep's order (start, swept values, law), or None
    for a key that is not one of the sweep's trials."""
    index, law, *values = key
    dimensions = (*((dimension_values(sweep, name), value) for name, value in zip(DIMENSIONS, values, strict=True)),)
    dimensions += ((sweep.laws, law),)
    if not 0 <= index < sweep.trials or any(value not in values for values, value in dimensions):
        return None
    return (index, *(values.index(value) for values, value in dimensions))


@contextlib.contextmanager
def sweep_lock(out_dir: Path):
    """An exclusive lock on out_dir for the duration; ScenarioError at once if another
    process holds it."""
    fd = os.open(out_dir / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)  # less the umask: a group resumes
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ScenarioError(f"another sweep is writing to {out_dir}; wait for it or use another --out") from None
        yield
    finally:
        os.close(fd)


HEALTH_EVERY = 1.0  # s between two calls of run_sweep's health check while it waits


def run_sweep(sweep_path, out_dir, executor, limit=None, progress=None, command=None, health=None) -> Path:
    """Runs every trial not already in out_dir/results.csv through `executor` (any
    concurrent.futures.Executor), appending each row, flushed, as it finishes
    (results.table.GrowingTable, which keeps every row when the file is replaced or
    removed meanwhile); at the end the table is sorted by trial, checked to hold every
    trial, and the report written. The folder is locked for the duration. Returns the
    table's path.

    `progress`, if given, is called with (done, total) at the start and after every row;
    `command` is the command line the report quotes; `health`, if given, is called every
    HEALTH_EVERY seconds while waiting and whenever a trial fails, and raises
    ScenarioError when the executor can no longer run trials (a cluster without workers).
    A trial that fails is a ScenarioError naming it; the rows before it are kept.
    """
    out_dir = Path(out_dir)
    check_sweep(sweep_path, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out_dir):
        sweep, bases = check_sweep(sweep_path, out_dir)  # again, now that no other sweep can write
        path = out_dir / "results.csv"
        resolved_text = resolved_sweep_text(sweep, bases)
        write_file_atomically(out_dir / RESOLVED_SWEEP, lambda f: f.write(resolved_text))
        files = file_digests(resolved_text)
        todo = trials(sweep, limit)
        belongs = lambda key: _position(sweep, key) is not None  # noqa: E731
        with GrowingTable(path, belongs) as table:
            missing = [t for t in todo if t.key not in table.rows]
            base_texts = {name: yaml_dump_typed(base) for name, base in bases.items()}
            futures = {executor.submit(run_trial_of_text, base_texts[t.robot], sweep, t, files): t for t in missing}
            done = len(todo) - len(missing)
            if progress:
                progress(done, len(todo))
            for future in _as_completed(futures, health):
                table.append(_result(future, futures[future], health))
                done += 1
                if progress:
                    progress(done, len(todo))
            table.finish(key=lambda row: _position(sweep, row_key(row)), expected={t.key for t in todo})
        write_report(path, out_dir, command or f"drake-vs-sweep {sweep_path} --out {out_dir}")
    return path


@functools.lru_cache(maxsize=4)
def _base(text: str) -> Scenario:
    """The base scenario of its YAML, parsed once a worker (run_trial does not change it)."""
    return scenario_from_yaml(text)


def run_trial_of_text(base_text: str, sweep: SweepConfig, trial: Trial, files: dict | None = None) -> dict:
    """run_trial on the trial's base scenario (its robot's) given as its YAML
    (yaml_dump_typed), as run_sweep sends it to the workers: a few kB, parsed once a
    worker, not at every trial. `files` ({path: SHA-256}, file_digests) are the user
    files as the sweep started: one changed since is a ScenarioError."""
    for path, digest in (files or {}).items():
        if file_digest(path) != digest:
            raise ScenarioError(f"{path} has changed since the sweep started")
    return run_trial(_base(base_text), sweep, trial)


def _as_completed(futures, health):
    """The futures as they finish, health() called between waits of HEALTH_EVERY."""
    pending = set(futures)
    while pending:
        done, pending = wait(pending, timeout=HEALTH_EVERY, return_when=FIRST_COMPLETED)
        yield from done
        if health is not None:
            health()


def _result(future, trial: Trial, health) -> dict:
    """A finished trial's row, checked as the table reads it back (check_row); its
    failure, or a row the table would not read (a value beyond any float), as one
    ScenarioError (the executor's health first: a lost cluster is the cause, not the
    trial)."""
    try:
        row = future.result()
    except ScenarioError as e:
        raise ScenarioError(f"trial {trial.index} ({trial.law}): {e}") from None
    except Exception as e:  # a worker killed, a cluster lost, or a fault: each stops the sweep
        if health is not None:
            health()
        what = " ".join(str(e).split()) or "no message"
        raise ScenarioError(f"trial {trial.index} ({trial.law}) failed: {type(e).__name__}: {what}") from None
    try:
        check_row(row)
    except ValueError as e:  # not appended: the table stays one that resumes
        raise ScenarioError(f"trial {trial.index} ({trial.law}): its row cannot be recorded: {e}") from None
    return row
