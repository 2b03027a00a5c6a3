"""Monte Carlo sweeps: random feasible starts, perturbations, and each law on the same draws.

A sweep file names a base scenario and the dimensions to sweep. Every trial is the base
scenario with one sampled start, one value of each perturbation and one law, simulated
through the same diagram as the simulate script. Trial k of seed s always draws the same
start and perturbations, whichever process or machine runs it.
"""

import contextlib
import dataclasses
import fcntl
import itertools
import math
import os
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.camera import project
from drake_vs.core.switching import LAWS
from drake_vs.diagram import simulate
from drake_vs.results.report import write_report
from drake_vs.results.summary import summarize
from drake_vs.results.table import append_rows, read_table, row_key, write_table
from drake_vs.results.writing import write_file_atomically
from drake_vs.scenario.checks import ScenarioError, check_magnitudes, check_run_length, check_scenario, load_scenario
from drake_vs.scenario.schema import OcclusionConfig, Scenario

MAX_DRAWS = 10_000  # rejection-sampling attempts per start
MAX_TRIALS = 1_000_000  # random starts in one sweep


@dataclass
class StartConfig:
    max_angle_deg: float = 180.0  # rotation angle of R_WC, uniform in [0, max] about a uniform axis [deg]
    distance: list[float] = field(default_factory=lambda: [0.5, 2.0])  # camera to target centroid [m], uniform
    lateral: float = 0.1  # optical axis passes within lateral * distance of the centroid


@dataclass
class FeatureLossConfig:
    start: float = 5.0  # s
    duration: float = 3.0  # s


@dataclass
class SweepConfig:
    base: str = "example2.yaml"  # base scenario, relative to the sweep file
    trials: int = 100  # random starts
    seed: int = 0
    laws: list[str] = field(default_factory=lambda: list(LAWS))
    duration: float | None = None  # override the base scenario's [s]
    stop_error: float | None = None  # override the base scenario's
    settle_time: float = 2.0  # overrides controller.settle_time: a trial ends once converged this long [s]
    start: StartConfig = field(default_factory=StartConfig)
    # Sweep dimensions: every combination of these values is run for every start and law.
    intrinsics_error: list[float] = field(default_factory=lambda: [0.0])  # K_hat off by up to +-X (fraction)
    pixel_noise: list[float] = field(default_factory=lambda: [0.0])  # px
    lost_points: list[int] = field(default_factory=lambda: [0])  # points hidden during feature_loss
    feature_loss: FeatureLossConfig = field(default_factory=FeatureLossConfig)


@dataclass(frozen=True)
class Trial:
    """One row of a sweep: a start index and a value of each dimension."""

    index: int
    law: str
    intrinsics_error: float
    pixel_noise: float
    lost_points: int

    @property
    def key(self) -> tuple:
        return (self.index, self.law, self.intrinsics_error, self.pixel_noise, self.lost_points)


def load_sweep(path) -> tuple[SweepConfig, Scenario]:
    """Reads a sweep file and its base scenario; raises ScenarioError naming the problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read sweep file: {getattr(e, 'strerror', None) or e}") from None
    try:
        sweep = yaml_load_typed(schema=SweepConfig, data=text)
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        raise ScenarioError(
            f"{path}: invalid sweep: {(str(e).strip().splitlines() or [type(e).__name__])[0]}"
        ) from None
    try:
        _check_sweep_values(sweep)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
    base = load_scenario(path.parent / sweep.base)
    if base.robot is not None:
        raise ScenarioError(f"{path}: the base scenario must use the free-flying camera")
    if max(sweep.lost_points) > len(base.points()):
        raise ScenarioError(f"{path}: lost_points exceeds the number of target points")
    # Every law and dimension value on the first start: what the overrides make of the
    # base scenario is checked here, before any worker starts.
    for trial in trials(sweep, limit=1):
        try:
            scenario = trial_scenario(base, sweep, trial)
            check_run_length(scenario)
        except ScenarioError as e:
            raise ScenarioError(f"{path}: trial {trial.index} ({trial.law}): {e}") from None
    return sweep, base


def _check_sweep_values(sweep: SweepConfig) -> None:
    check_magnitudes(sweep)
    if not 1 <= sweep.trials <= MAX_TRIALS or not set(sweep.laws) <= set(LAWS) or not sweep.laws:
        raise ScenarioError(f"trials must be in 1..{MAX_TRIALS:,} and laws among {', '.join(LAWS)}")
    if sweep.seed < 0:
        raise ScenarioError(f"seed must be non-negative, got {sweep.seed}")
    for name in ("laws", "intrinsics_error", "pixel_noise", "lost_points"):
        values = getattr(sweep, name)
        if len(set(values)) != len(values):
            raise ScenarioError(f"{name} lists a value twice: {values}")
    if len(sweep.start.distance) != 2:
        raise ScenarioError("start.distance must be [low, high]")
    low, high = sweep.start.distance
    if not 0 < low <= high or not 0 < sweep.start.max_angle_deg <= 180 or sweep.start.lateral < 0:
        raise ScenarioError("start.distance must be 0 < low <= high, start.max_angle_deg in (0, 180], lateral >= 0")
    if not sweep.intrinsics_error or not sweep.pixel_noise or not sweep.lost_points:
        raise ScenarioError("intrinsics_error, pixel_noise and lost_points need at least one value each")
    if min(sweep.intrinsics_error) < 0 or min(sweep.pixel_noise) < 0 or min(sweep.lost_points) < 0:
        raise ScenarioError("perturbations must be non-negative")
    if max(sweep.intrinsics_error) >= 1:
        raise ScenarioError("intrinsics_error is a fraction of K and must be below 1")
    if sweep.duration is not None and sweep.duration <= 0:
        raise ScenarioError(f"duration must be positive, got {sweep.duration}")
    if sweep.stop_error is not None and sweep.stop_error <= 0:
        raise ScenarioError(f"stop_error must be positive, got {sweep.stop_error}")
    if sweep.settle_time < 0:
        raise ScenarioError(f"settle_time must be non-negative, got {sweep.settle_time}")
    if sweep.feature_loss.start < 0 or sweep.feature_loss.duration <= 0:
        raise ScenarioError("feature_loss needs start >= 0 and duration > 0")


def trials(sweep: SweepConfig, limit: int | None = None) -> list[Trial]:
    """Every trial of the sweep (the first `limit` starts only, if given), in a fixed order."""
    starts = range(min(sweep.trials, limit) if limit else sweep.trials)
    grid = itertools.product(starts, sweep.intrinsics_error, sweep.pixel_noise, sweep.lost_points, sweep.laws)
    return [Trial(k, law, e, noise, lost) for k, e, noise, lost, law in grid]


def sample_start(base: Scenario, sweep: SweepConfig, index: int) -> RigidTransform:
    """The start X_WC of trial `index`: a random rotation and distance, accepted only when
    every point is in front of the camera and inside the image."""
    rng = np.random.default_rng([sweep.seed, index])
    p_WP, K = base.points(), base.K()
    centroid = p_WP.mean(axis=0)
    bands = base.bands()
    for _ in range(MAX_DRAWS):
        axis = rng.normal(size=3)
        angle = math.radians(sweep.start.max_angle_deg) * rng.uniform()
        R_WC = RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis)))
        distance = rng.uniform(*sweep.start.distance)
        offset = sweep.start.lateral * distance * rng.uniform(-1, 1, 2)
        p_WC = centroid - R_WC @ np.array([offset[0], offset[1], distance])
        X_WC = RigidTransform(R_WC, p_WC)
        pixels, depths = project(p_WP, X_WC, K)
        if np.all(depths > 0) and np.all(bands.distances(pixels) >= 0):
            return X_WC
    raise ScenarioError(f"no feasible start found for trial {index} in {MAX_DRAWS} draws")


def trial_scenario(base: Scenario, sweep: SweepConfig, trial: Trial) -> Scenario:
    """The base scenario with the trial's start, law and perturbations."""
    rng = np.random.default_rng([sweep.seed, trial.index, 1])  # the perturbations' own stream
    X_WC = sample_start(base, sweep, trial.index)
    angle_axis = X_WC.rotation().ToAngleAxis()
    K_hat = base.K().copy()
    K_hat[[0, 1, 0, 1], [0, 1, 2, 2]] *= 1.0 + trial.intrinsics_error * rng.uniform(-1, 1, 4)
    lost = rng.choice(len(base.points()), size=trial.lost_points, replace=False).tolist()
    loss = sweep.feature_loss
    camera = dataclasses.replace(
        base.camera,
        K_estimate=K_hat.tolist() if trial.intrinsics_error > 0 else base.camera.K_estimate,
        pixel_noise=trial.pixel_noise,
        occlusions=[OcclusionConfig(loss.start, loss.start + loss.duration, lost)] if lost else [],
    )
    controller = dataclasses.replace(
        base.controller,
        law=trial.law,
        stop_error=sweep.stop_error if sweep.stop_error is not None else base.controller.stop_error,
        settle_time=sweep.settle_time,
    )
    simulation = dataclasses.replace(
        base.simulation,
        duration=sweep.duration if sweep.duration is not None else base.simulation.duration,
        seed=sweep.seed * 1_000_003 + trial.index,
    )
    scenario = dataclasses.replace(
        base,
        camera=camera,
        controller=controller,
        simulation=simulation,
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
    summary = summarize(simulate(scenario, until_settled=True), scenario)
    centroid = scenario.points().mean(axis=0)
    return {
        "trial": trial.index,
        "law": trial.law,
        "intrinsics_error": trial.intrinsics_error,
        "pixel_noise": trial.pixel_noise,
        "lost_points": trial.lost_points,
        "start_angle_deg": math.degrees(float(np.linalg.norm(scenario.initial_camera.rotation))),
        "start_distance": float(np.linalg.norm(np.asarray(scenario.initial_camera.position) - centroid)),
        "fov_kept": summary["fov_kept"],
        "converged": summary["converged"],
        "time_to_converge": summary["time_to_converge"],
        "min_margin_px": summary["min_margin_px"],
        "path_ratio": summary["path_length"] / summary["straight_line_length"],
        "max_distance_to_target": summary["max_distance_to_target"],
        "final_position_error": summary["final_position_error"],
        "final_rotation_error": summary["final_rotation_error"],
        "settled_image_error_px": summary["settled_image_error_px"],
        "switches": summary["switches"],
        **{f"ticks_{name}": count for name, count in summary["ticks"].items()},
        "wall_time": summary["wall_time"],
    }


RESOLVED_SWEEP = "resolved_sweep.yaml"  # beside the table: the sweep it holds the trials of
LOCK = ".lock"


def resolved_sweep_text(sweep: SweepConfig, base: Scenario) -> str:
    """The sweep as run: its settings and its base scenario's content (not file names).
    A table is resumed only by the sweep whose text this is."""
    return "# sweep\n" + yaml_dump_typed(dataclasses.replace(sweep, base="")) + "# base\n" + yaml_dump_typed(base)


def check_sweep(sweep_path, out_dir) -> tuple[SweepConfig, Scenario]:
    """Every check of a sweep into out_dir that can fail before a trial runs: the sweep
    file and the scenario of every law and dimension value (load_sweep), the output
    folder and its table (read strictly), and that the table is this sweep's. Raises
    ScenarioError naming the problem."""
    sweep, base = load_sweep(sweep_path)
    out_dir = Path(out_dir)
    for name in ("", "results.csv", "report.md", "figures", RESOLVED_SWEEP, LOCK):
        if (out_dir / name).is_symlink():
            raise ScenarioError(f"{out_dir / name} is a symbolic link; use another --out")
    if out_dir.exists() and not out_dir.is_dir():
        raise ScenarioError(f"{out_dir} exists and is not a folder")
    for name, kind in (("results.csv", "file"), (RESOLVED_SWEEP, "file"), ("report.md", "file"), ("figures", "folder")):
        path = out_dir / name
        if path.exists() and (path.is_dir() if kind == "file" else not path.is_dir()):
            raise ScenarioError(f"{path} is not a {kind}; use another --out")
    table = out_dir / "results.csv"
    rows = read_table(table)
    resolved = out_dir / RESOLVED_SWEEP
    if table.exists():
        if not resolved.exists():
            raise ScenarioError(f"{table} has no {RESOLVED_SWEEP} beside it; use another --out")
        if resolved.read_bytes() != resolved_sweep_text(sweep, base).encode():
            raise ScenarioError(f"{table} holds another sweep's trials (see {resolved}); use another --out")
    for number, row in enumerate(rows, start=2):
        if _position(sweep, row_key(row)) is None:
            raise ScenarioError(f"{table} line {number}: a trial that is not in this sweep")
    return sweep, base


def _position(sweep: SweepConfig, key: tuple):
    """Where a trial key sorts in the sweep's order (start, swept values, law), or None
    for a key that is not one of the sweep's trials."""
    index, law, intrinsics_error, pixel_noise, lost_points = key
    dimensions = (
        (sweep.intrinsics_error, intrinsics_error),
        (sweep.pixel_noise, pixel_noise),
        (sweep.lost_points, lost_points),
        (sweep.laws, law),
    )
    if not 0 <= index < sweep.trials or any(value not in values for values, value in dimensions):
        return None
    return (index, *(values.index(value) for values, value in dimensions))


@contextlib.contextmanager
def sweep_lock(out_dir: Path):
    """An exclusive lock on out_dir for the duration; ScenarioError at once if another
    process holds it."""
    fd = os.open(out_dir / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ScenarioError(f"another sweep is writing to {out_dir}; wait for it or use another --out") from None
        yield
    finally:
        os.close(fd)


def run_sweep(sweep_path, out_dir, executor, limit=None, progress=None, command=None) -> Path:
    """Runs every trial not already in out_dir/results.csv through `executor` (any
    concurrent.futures.Executor), appending each row, flushed, as it finishes; at the end
    the table is sorted by trial and the report written. The folder is locked for the
    duration. Returns the table's path.

    `progress`, if given, is called with (done, total) at the start and after every row;
    `command` is the command line the report quotes.
    """
    out_dir = Path(out_dir)
    check_sweep(sweep_path, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out_dir):
        sweep, base = check_sweep(sweep_path, out_dir)  # again, now that no other sweep can write
        path = out_dir / "results.csv"
        write_file_atomically(out_dir / RESOLVED_SWEEP, lambda f: f.write(resolved_sweep_text(sweep, base)))
        rows = read_table(path)
        write_table(path, rows)  # drops a row torn by an interrupt, keeps every complete one
        todo = trials(sweep, limit)
        finished = {row_key(row) for row in rows}
        missing = [t for t in todo if t.key not in finished]
        futures = [executor.submit(run_trial, base, sweep, t) for t in missing]
        if progress:
            progress(len(todo) - len(missing), len(todo))
        f, writer = append_rows(path)
        with f:
            for count, future in enumerate(as_completed(futures), start=len(todo) - len(missing) + 1):
                writer.writerow(future.result())
                f.flush()
                if progress:
                    progress(count, len(todo))
        write_table(path, sorted(read_table(path), key=lambda row: _position(sweep, row_key(row))))
        write_report(path, out_dir, command or f"drake-vs-sweep {sweep_path} --out {out_dir}")
    return path
