"""Monte Carlo sweeps: random feasible starts, perturbations, and each law on the same draws.

A sweep file names a base scenario and the dimensions to sweep. Every trial is the base
scenario with one sampled start, one value of each perturbation and one law, simulated
through the same diagram as the simulate script. Trial k of seed s always draws the same
start and perturbations, whichever process or machine runs it.
"""

import csv
import dataclasses
import itertools
import math
import os
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.camera import project
from drake_vs.diagram import simulate
from drake_vs.results import summarize
from drake_vs.scenario import OcclusionConfig, Scenario, ScenarioError, check_scenario, load_scenario
from drake_vs.switching import LAWS, Mode

MAX_DRAWS = 10_000  # rejection-sampling attempts per start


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
    if sweep.trials < 1 or not set(sweep.laws) <= set(LAWS) or not sweep.laws:
        raise ScenarioError(f"{path}: trials must be positive and laws among {', '.join(LAWS)}")
    low, high = sweep.start.distance
    if not 0 < low <= high or not 0 < sweep.start.max_angle_deg <= 180:
        raise ScenarioError(f"{path}: start.distance must be 0 < low <= high, start.max_angle_deg in (0, 180]")
    if min(sweep.intrinsics_error) < 0 or min(sweep.pixel_noise) < 0 or min(sweep.lost_points) < 0:
        raise ScenarioError(f"{path}: perturbations must be non-negative")
    base = load_scenario(path.parent / sweep.base)
    if base.robot is not None:
        raise ScenarioError(f"{path}: the base scenario must use the free-flying camera")
    if max(sweep.lost_points) > len(base.points()):
        raise ScenarioError(f"{path}: lost_points exceeds the number of target points")
    return sweep, base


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


COLUMNS = (
    ["trial", "law", "intrinsics_error", "pixel_noise", "lost_points", "start_angle_deg", "start_distance"]
    + ["fov_kept", "converged", "time_to_converge", "min_margin_px", "path_ratio", "max_distance_to_target"]
    + ["final_position_error", "final_rotation_error", "settled_image_error_px", "switches"]
    + [f"ticks_{mode.name}" for mode in Mode]
    + ["wall_time"]
)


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


def row_key(row: dict) -> tuple:
    """The Trial.key of a row read back from the table (all values as text)."""
    return (
        int(row["trial"]),
        row["law"],
        float(row["intrinsics_error"]),
        float(row["pixel_noise"]),
        int(row["lost_points"]),
    )


def check_table_columns(path: Path) -> None:
    """Raises ScenarioError when a results table exists with other columns than COLUMNS (a
    table of another version): resuming would drop all its rows."""
    if not path.exists():
        return
    with open(path, newline="") as f:
        header = next(csv.reader(f), None)
    if header is not None and header != COLUMNS:
        raise ScenarioError(f"{path} has other columns than this version writes; use another --out")


def read_table(path: Path) -> list[dict]:
    """The complete rows of a results table (a row cut short by an interrupt is dropped)."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [row for row in csv.DictReader(f) if None not in row.values() and len(row) == len(COLUMNS)]


def write_table(path: Path, rows: list[dict]) -> None:
    """Writes the whole table atomically (a staging file moved into place)."""
    staging = path.with_name(f".{path.name}.partial")
    with open(staging, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(staging, path)


def run_sweep(sweep_path, out_dir, executor, limit=None, progress=None) -> Path:
    """Runs every trial not already in out_dir/results.csv through `executor` (any
    concurrent.futures.Executor), appending each row, flushed, as it finishes; at the end
    the table is sorted by trial. Returns the table's path.

    `progress`, if given, is called with (done, total) at the start and after every row.
    """
    sweep, base = load_sweep(sweep_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "results.csv"
    check_table_columns(path)
    todo = trials(sweep, limit)
    order = {t.key: i for i, t in enumerate(todo)}
    rows = [row for row in read_table(path) if row_key(row) in order]
    write_table(path, rows)  # drops a row torn by an interrupt, keeps every complete one
    finished = {row_key(row) for row in rows}
    futures = [executor.submit(run_trial, base, sweep, t) for t in todo if t.key not in finished]
    if progress:
        progress(len(rows), len(todo))
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        for count, future in enumerate(as_completed(futures), start=len(rows) + 1):
            writer.writerow(future.result())
            f.flush()
            if progress:
                progress(count, len(todo))
    write_table(path, sorted(read_table(path), key=lambda row: order[row_key(row)]))
    return path
