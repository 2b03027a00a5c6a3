"""The field-of-view servoing benchmark: canonical tasks, every law, one table.

A benchmark file (diagrams/benchmark.yaml) names the laws, the tasks and the variants.
A task is a start off the goal pose: the camera turned about an axis (through its own
centre, or through the target's centroid: an orbit), then moved, or a scenario's own
start (the paper's examples). The tasks after Gans, Corke and Hutchinson, "Performance
tests for visual servo control systems" (2002), break one law or another: a rotation
about the optical axis (IBVS retreats), a large one about an axis parallel to the image
plane (PBVS loses points), a translation along the optical axis or across it. Beside
them, random starts measure general motion, and each variant runs the fixed tasks again
perturbed: pixel noise, an intrinsics estimate off, latency, wrong matches, an arm.

Underneath, the benchmark is sweeps (drake_vs.sweep): one for each base scenario and
variant, its tasks as the sweep's fixed starts, and one of random starts. Each is
written as a sweep file under OUT/sweeps/ and run by run_sweep into a folder beside it,
on local processes or a Dask cluster, resumable, with the sweep's determinism. Its
rows are then gathered, named by task and variant, into benchmark.csv.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_vs.core.rotation import rotation_from_exponential
from drake_vs.policy import POLICY
from drake_vs.results.table import read_table
from drake_vs.results.writing import write_file_atomically
from drake_vs.scenario.checks import ScenarioError, check_magnitudes, load_scenario
from drake_vs.scenario.files import check_unquoted_numbers, parse_yaml, read_text
from drake_vs.scenario.quantities import initial_pose, target_points
from drake_vs.scenario.schema import InitialCameraConfig, Scenario
from drake_vs.sweep import (
    FROM_BASE,
    BudgetConfig,
    LawSpeedConfig,
    StartConfig,
    SweepConfig,
    check_sweep,
    reach_check,
    run_sweep,
    sweep_lock,
)

ABOUT = ("camera", "target")  # what a task's rotation turns the camera about


@dataclass
class TaskConfig:
    """A fixed start, off the goal pose C* (the world frame W of its base scenario)."""

    name: str = ""  # a name of letters, digits and _ (unique)
    family: str = ""  # the table the task is reported in
    base: str = "example2.yaml"  # scenario (relative to the benchmark file): target, camera, servo, goal
    from_base: bool = False  # start at the base's own initial_camera (rotation/translation unused)
    rotation_deg: float = 0.0  # the camera turned this much [deg] ...
    axis: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # ... about this axis (in C*) ...
    about: str = "camera"  # ... through the camera's centre, or the target's centroid ("target": an orbit)
    # then moved by this (in C*) [goal distances]: in units of the goal's distance to the target's centroid
    translation: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class RandomStartsConfig:
    """General motion: random starts drawn as the global sweep draws them."""

    family: str = "general motion"  # the table they are reported in
    base: str = "example2.yaml"  # scenario (relative to the benchmark file)
    starts: int = 300  # how many
    start: StartConfig = field(default_factory=StartConfig)  # how they are drawn, as a sweep draws them


@dataclass
class VariantConfig:
    """The fixed tasks run again with one perturbation (None: the base's value)."""

    name: str = ""  # a name of letters, digits and _ (unique; not nominal)
    pixel_noise: float | None = None  # [px]
    intrinsics_error: float = 0.0  # K_hat off by up to +-this fraction, drawn per task
    latency: float | None = None  # [s]
    frame_drop: float | None = None  # fraction of frames lost
    outliers: float | None = None  # fraction of wrong matches
    # Another scene in place of a task's base (an arm's: its target scaled, its robot):
    # {task base: scenario}; a task whose base is not listed is not run in this variant.
    bases: dict[str, str] | None = None


@dataclass
class QuickConfig:
    """What --quick runs: a few tasks, the first random starts, some variants."""

    tasks: list[str] = field(default_factory=list)  # the tasks' names
    random_starts: int = 10  # the first of random.starts (at most all of them)
    variants: list[str] = field(default_factory=list)  # the variants' names


@dataclass
class TuningConfig:
    """What drake-vs-benchmark --tune chooses each law's speed on: seeded random starts
    (drawn as random.start draws them, on random.base) that the benchmark does not use,
    and the candidates."""

    seed: int = 1  # of its random starts: not the benchmark's seed
    starts: int = 12  # how many
    # speed paper's candidates, each law's gains times these (1 among them: the baseline);
    # speed fastest is tried beside them
    gain_scales: list[float] = field(default_factory=lambda: [1.0, 2.0, 4.0, 8.0, 16.0, 32.0])


@dataclass
class TunedConfig:
    """A file of each law's speed, as drake-vs-benchmark --tune writes it."""

    laws: dict[str, LawSpeedConfig] = field(default_factory=dict)  # by law name


@dataclass
class BenchmarkConfig:
    """A benchmark file: what drake-vs-benchmark runs."""

    laws: list[str] = field(default_factory=lambda: ["switching"])  # each runs every task: names, cbf_NAME
    seed: int = 0  # of the random starts and the perturbations
    duration: float = 300.0  # a run's longest [s]
    stop_error: float = 2e-4  # converged below this image error, in place of each base's [normalised units]
    settle_time: float = 2.0  # converged this long ends a run [s]
    tasks: list[TaskConfig] = field(default_factory=list)  # the fixed starts
    random: RandomStartsConfig = field(default_factory=RandomStartsConfig)  # general motion
    variants: list[VariantConfig] = field(default_factory=list)  # the fixed tasks again, perturbed
    quick: QuickConfig = field(default_factory=QuickConfig)  # what --quick runs
    # One actuation budget laid over every base and law (controller.max_twist and
    # max_acceleration); None: each base's own.
    budget: BudgetConfig | None = None
    # Each law's speed, a file that drake-vs-benchmark --tune writes (relative to the
    # benchmark file); empty: every law as its base runs it.
    tuned: str = ""
    tuning: TuningConfig = field(default_factory=TuningConfig)  # what --tune chooses the speeds on


NOMINAL = "nominal"  # the variant name of the tasks as given


@dataclass(frozen=True)
class Part:
    """One sweep of the benchmark: its name (its file OUT/sweeps/NAME.yaml and its folder
    OUT/sweeps/NAME/), the sweep, and what names its rows: the task of each start (None:
    random starts, of `family`), and the variant."""

    name: str
    sweep: SweepConfig
    tasks: tuple[TaskConfig, ...] | None
    family: str
    variant: str
    unreached: tuple[str, ...] = ()  # the tasks left out: its robot does not reach their start with room


def load_benchmark(path) -> BenchmarkConfig:
    """Reads and checks a benchmark file; ScenarioError naming the problem."""
    path = Path(path)
    text = read_text(path, "benchmark file")
    check_unquoted_numbers(path, BenchmarkConfig, parse_yaml(path, text))
    try:
        bench = yaml_load_typed(schema=BenchmarkConfig, data=text)
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        said = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ScenarioError(f"{path}: invalid benchmark: {said}") from None
    try:
        _check(bench)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
    return bench


def _check(bench: BenchmarkConfig) -> None:
    check_magnitudes(bench)
    names = [task.name for task in bench.tasks]
    for task in bench.tasks:
        if not task.name.isidentifier():
            raise ScenarioError(f"task name {task.name!r} is not a name of letters, digits and _")
        if not task.family:
            raise ScenarioError(f"task {task.name} has no family")
        if task.about not in ABOUT:
            raise ScenarioError(f"task {task.name}: about must be one of {', '.join(ABOUT)}, got {task.about!r}")
        if len(task.axis) != 3 or not np.linalg.norm(task.axis) > 0 or len(task.translation) != 3:
            raise ScenarioError(f"task {task.name}: axis (non-zero) and translation need 3 numbers each")
    variants = [variant.name for variant in bench.variants]
    for kind, listed in (("task", names), ("variant", variants)):
        twice = sorted({name for name in listed if listed.count(name) > 1})
        if twice:
            raise ScenarioError(f"the {kind} {twice[0]} is listed twice")
    for variant in bench.variants:
        if not variant.name.isidentifier() or variant.name == NOMINAL:
            raise ScenarioError(f"variant name {variant.name!r} must be a name of letters, digits and _, not {NOMINAL}")
    for kind, wanted, known in (("task", bench.quick.tasks, names), ("variant", bench.quick.variants, variants)):
        unknown = [name for name in wanted if name not in known]
        if unknown:
            raise ScenarioError(f"quick lists the {kind} {unknown[0]}, which the benchmark does not have")
    if not bench.laws or len(set(bench.laws)) != len(bench.laws):
        raise ScenarioError(f"laws needs at least one law, each once, got {bench.laws}")
    if not 0 <= bench.random.starts <= 100_000 or bench.quick.random_starts < 0:
        raise ScenarioError("random.starts must be in 0..100,000, and quick.random_starts non-negative")
    if not bench.tasks and not bench.random.starts:
        raise ScenarioError("a benchmark needs a task or random starts")
    tuning = bench.tuning
    if tuning.seed == bench.seed or tuning.seed < 0 or not 1 <= tuning.starts <= 10_000:
        raise ScenarioError("tuning.seed must be non-negative and not the benchmark's seed, tuning.starts in 1..10,000")
    if (
        1.0 not in tuning.gain_scales
        or min(tuning.gain_scales) <= 0
        or len(set(tuning.gain_scales)) != len(tuning.gain_scales)
    ):
        raise ScenarioError(
            f"tuning.gain_scales must be positive, each once, with 1 among them, got {tuning.gain_scales}"
        )


def task_start(task: TaskConfig, base: Scenario) -> RigidTransform:
    """The task's start X_WC (W: the goal camera frame C*): turned by rotation_deg about
    the axis through the camera's centre or the target's centroid, then moved by
    translation times the goal's distance to that centroid; or the base's own start."""
    if task.from_base:
        return initial_pose(base)
    centroid = target_points(base).mean(axis=0)
    axis = np.asarray(task.axis, dtype=float) / np.linalg.norm(task.axis)
    R_WC = RotationMatrix(AngleAxis(math.radians(task.rotation_deg), axis))
    pivot = centroid if task.about == "target" else np.zeros(3)
    p_WC = pivot - R_WC @ pivot + np.linalg.norm(centroid) * np.asarray(task.translation, dtype=float)
    return RigidTransform(R_WC, p_WC)


def load_tuned(path: Path) -> TunedConfig:
    """Reads a file of each law's speed (TunedConfig); ScenarioError naming the problem."""
    text = read_text(path, "file of tuned speeds")
    check_unquoted_numbers(path, TunedConfig, parse_yaml(path, text))
    try:
        return yaml_load_typed(schema=TunedConfig, data=text)
    except Exception as e:  # the loader raises many types; each means the file does not fit the schema
        said = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ScenarioError(f"{path}: invalid file of tuned speeds: {said}") from None


def _pose(start: InitialCameraConfig) -> RigidTransform:
    return RigidTransform(rotation_from_exponential(start.rotation), start.position)


def _start_config(X_WC: RigidTransform) -> InitialCameraConfig:
    angle_axis = X_WC.rotation().ToAngleAxis()
    return InitialCameraConfig(
        rotation=(angle_axis.angle() * angle_axis.axis()).tolist(), position=X_WC.translation().tolist()
    )


def parts(bench: BenchmarkConfig, folder: Path, quick: bool = False, laws=None, policy: str = "") -> list[Part]:
    """The benchmark's sweeps: for each variant (nominal first) and each base scenario,
    one of its fixed tasks; then one of random starts (nominal). Bases are found
    relative to `folder` and written as absolute paths. --quick: its tasks, variants and
    random starts only. `laws` replaces the file's; a policy ("module:callable") is
    scored beside them, as the law named policy."""
    laws = list(laws or bench.laws) + ([POLICY] if policy else [])
    tasks = [t for t in bench.tasks if t.name in bench.quick.tasks] if quick else bench.tasks
    variants = [v for v in bench.variants if v.name in bench.quick.variants] if quick else bench.variants
    tuned = load_tuned(folder / bench.tuned).laws if bench.tuned else {}
    common = dict(
        laws=laws,
        seed=bench.seed,
        duration=bench.duration,
        stop_error=bench.stop_error,
        settle_time=bench.settle_time,
        policy=policy,
        budget=bench.budget,
        law_speeds={law: tuned[law] for law in laws if law in tuned},
    )
    found = []
    for variant in [VariantConfig(name=NOMINAL), *variants]:
        by_base: dict[str, list[TaskConfig]] = {}
        for task in tasks:
            base = task.base if variant.bases is None else variant.bases.get(task.base)
            if base is not None:
                by_base.setdefault(base, []).append(task)
        for base, group in by_base.items():
            base_path = (folder / base).resolve()
            scenario = load_scenario(base_path)
            starts = [_start_config(task_start(task, scenario)) for task in group]
            unreached = ()
            if scenario.robot is not None:  # as the sweep checks a fixed start, from the same numbers
                reaches = reach_check(scenario)
                kept = [reaches(_pose(start)) for start in starts]
                unreached = tuple(task.name for task, ok in zip(group, kept, strict=True) if not ok)
                group = [task for task, ok in zip(group, kept, strict=True) if ok]
                starts = [start for start, ok in zip(starts, kept, strict=True) if ok]
            if not group:
                continue
            sweep = SweepConfig(
                base=str(base_path),
                trials=len(group),
                starts=starts,
                intrinsics_error=[variant.intrinsics_error],
                **{name: None if getattr(variant, name) is None else [getattr(variant, name)] for name in FROM_BASE},
                **common,
            )
            found.append(Part(f"{Path(base).stem}-{variant.name}", sweep, tuple(group), "", variant.name, unreached))
    starts = min(bench.quick.random_starts, bench.random.starts) if quick else bench.random.starts
    if starts:
        sweep = SweepConfig(
            base=str((folder / bench.random.base).resolve()), trials=starts, start=bench.random.start, **common
        )
        found.append(Part(f"random-{NOMINAL}", sweep, None, bench.random.family, NOMINAL))
    names = [part.name for part in found]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ScenarioError(f"two of its sweeps would be named {twice[0]}: give the base scenarios other file names")
    return found


# What a benchmark's folder holds: its outputs, and its sweeps' files and folders.
OUTPUTS = ("benchmark.csv", "BENCHMARK.md", "heatmap.png", "tuned.yaml", "TUNING.md")
LOCK = ".lock"


SWEEP_MARK = "# One of the sweeps of a benchmark, written by drake-vs-benchmark.\n"  # its sweep files' first line


def check_benchmark_folder(out: Path) -> None:
    """Raises ScenarioError unless `out` is absent, empty or a benchmark's folder: the
    outputs, each as a benchmark writes it, sweeps/ with the benchmark's sweep files and
    folders, the lock, and the staging files of its writes. Nothing of a user's is ever
    replaced."""
    if out.is_symlink():
        raise ScenarioError(f"{out} is a symbolic link; use another --out")
    if not out.exists():
        return
    if not out.is_dir():
        raise ScenarioError(f"{out} exists and is not a folder")
    for entry in sorted(out.iterdir()):
        name = entry.name
        if name.startswith(".") and any(name.startswith(f".{o}.staging-") for o in OUTPUTS):
            continue
        if name not in (*OUTPUTS, "sweeps", LOCK):
            raise ScenarioError(f"{out} holds {name!r}, which is not a benchmark's; use another --out")
        if entry.is_symlink() or entry.is_dir() != (name == "sweeps") or not _ours(entry):
            raise ScenarioError(f"{entry} is not what a benchmark writes there; use another --out")
    sweeps = out / "sweeps"
    for entry in sorted(sweeps.iterdir()) if sweeps.is_dir() else ():
        ours = entry.is_dir() or entry.name.startswith(".") or (entry.suffix == ".yaml" and _starts_with_mark(entry))
        if entry.is_symlink() or not ours:
            raise ScenarioError(
                f"{out} holds {'sweeps/' + entry.name!r}, which is not a benchmark's; use another --out"
            )


def _ours(entry: Path) -> bool:
    """Whether an output in a benchmark's folder is one a benchmark wrote."""
    from drake_vs.results.benchmark_report import CSV_COLUMNS, EARLIER_CSV_COLUMNS, TITLE
    from drake_vs.results.png import is_our_png

    if entry.name == "heatmap.png":
        return is_our_png(entry)
    from drake_vs.tuning import TUNED_MARK, TUNING_TITLE

    marks = {
        "benchmark.csv": (",".join(CSV_COLUMNS), ",".join(EARLIER_CSV_COLUMNS)),
        "BENCHMARK.md": (TITLE,),
        "tuned.yaml": (TUNED_MARK,),
        "TUNING.md": (TUNING_TITLE,),
    }
    if entry.name in marks:
        with open(entry, "rb") as f:
            first = f.readline(max(len(mark) for mark in marks[entry.name]) + 2)
        return first.decode(errors="replace").rstrip("\r\n") in marks[entry.name]
    return True


def _starts_with_mark(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(len(SWEEP_MARK)) == SWEEP_MARK.encode()


def check_benchmark(bench_path, out, quick=False, laws=None, policy="", tune=False) -> list[tuple[Part, str]]:
    """Every check that can fail before a run: the benchmark file, each of its sweeps as
    the sweep checks it (its laws and every fixed start too; with tune, --tune's sweeps
    instead), and the output folder, with the sweeps done so far in it. Returns each part
    with its sweep file's text. Raises ScenarioError naming the problem; writes nothing."""
    from drake_vs.tuning import tuning_parts

    bench_path, out = Path(bench_path), Path(out)
    bench = load_benchmark(bench_path)
    if tune:
        found = tuning_parts(bench, bench_path.parent, laws)
    else:
        found = parts(bench, bench_path.parent, quick, laws, policy)
    if quick and not found:
        raise ScenarioError(
            f"{bench_path}: --quick selects no run: its quick section names the tasks and random_starts it runs"
        )
    check_benchmark_folder(out)
    checked = []
    for part in found:
        text = SWEEP_MARK + yaml_dump_typed(part.sweep)
        try:
            check_sweep(out / "sweeps" / f"{part.name}.yaml", out / "sweeps" / part.name, text)
        except ScenarioError as e:
            raise ScenarioError(f"{bench_path}: its sweep {part.name}: {e}") from None
        checked.append((part, text))
    return checked


def run_benchmark(
    bench_path, out, executor, quick=False, laws=None, policy="", progress=None, health=None, command=""
) -> list[dict]:
    """Runs every sweep of the benchmark (parts) not already done into out/sweeps/, then
    writes benchmark.csv, BENCHMARK.md and heatmap.png from their rows; returns the rows.
    The folder is locked for the duration. progress(done, total) counts runs."""
    from drake_vs.results.benchmark_report import write_benchmark_outputs

    out = Path(out)
    check_benchmark(bench_path, out, quick, laws, policy)
    out.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out):
        checked = check_benchmark(bench_path, out, quick, laws, policy)  # again, now that no other can write
        found = run_parts(out, checked, executor, progress, health, command)
        rows = [row for part in found for row in part_rows(part, out / "sweeps" / part.name / "results.csv")]
        write_benchmark_outputs(out, rows, found, command)
    return rows


def run_parts(out: Path, checked: list[tuple[Part, str]], executor, progress, health, command: str) -> list[Part]:
    """Writes each checked part's sweep file into out/sweeps/ and runs the sweeps not done
    (run_sweep, resumable); returns the parts. progress(done, total) counts runs."""
    found = [part for part, _ in checked]
    (out / "sweeps").mkdir(exist_ok=True)
    for part, text in checked:
        file = out / "sweeps" / f"{part.name}.yaml"
        if not file.is_file() or file.read_text() != text:
            write_file_atomically(file, lambda f, text=text: f.write(text))
    total = sum(part.sweep.trials * len(part.sweep.laws) for part in found)
    done = 0
    for part in found:

        def counted(finished, _, before=done):
            if progress:
                progress(before + finished, total)

        try:
            run_sweep(
                out / "sweeps" / f"{part.name}.yaml",
                out / "sweeps" / part.name,
                executor,
                progress=counted,
                health=health,
                command=f"{command} (its sweep {part.name})",
            )
        except ScenarioError as e:
            raise ScenarioError(f"its sweep {part.name}: {e}") from None
        done += part.sweep.trials * len(part.sweep.laws)
    return found


def part_rows(part: Part, table: Path) -> list[dict]:
    """The rows of one of the benchmark's sweeps, each named by its task, family and
    variant (a random start: `start_K`)."""
    named = []
    for row in read_table(table):
        k = int(row["trial"])
        task = part.tasks[k] if part.tasks is not None else None
        named.append(
            {
                "task": task.name if task else f"start_{k}",
                "family": task.family if task else part.family,
                "variant": part.variant,
                **row,
            }
        )
    return named
