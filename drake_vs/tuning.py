"""drake-vs-benchmark --tune: each law's speed chosen by one rule, on starts the benchmark
does not use.

Under the benchmark's budget, each law runs the tuning starts (tuning.starts random
starts of tuning.seed, drawn as the benchmark's random starts are, on random.base) with
every candidate: speed paper with its gains times each of tuning.gain_scales, and speed
fastest. The rule, the same for every law:

- a candidate qualifies when it succeeds (converged, every point kept) on at least as
  many tuning starts as the law's own gains (paper, times 1) and keeps every point on
  at least as many;
- the chosen one is the qualifying candidate with the least median time to converge, a
  run that did not converge counting as the benchmark's duration; the first in the list
  among equals (the gentler).

The choice is written to tuned.yaml, which a benchmark file names as `tuned` (the
shipped one: diagrams/benchmark_tuned.yaml), and TUNING.md gives every candidate's
figures.
"""

from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drake_vs.benchmark import BenchmarkConfig, Part, TunedConfig, check_benchmark, run_parts
from drake_vs.results.table import read_table
from drake_vs.results.writing import write_file_atomically
from drake_vs.sweep import LawSpeedConfig, SweepConfig, sample_start, sweep_lock

TUNED_MARK = "# Each law's speed, chosen by drake-vs-benchmark --tune (drake_vs.tuning states the rule)."
TUNING_TITLE = "# Speeds chosen by drake-vs-benchmark --tune"
TUNING = "tuning"  # the family and the variant of --tune's sweeps


def candidates(bench: BenchmarkConfig) -> list[tuple[str, LawSpeedConfig]]:
    """(label, speed) of every candidate, in the order the rule prefers among equals."""
    found = [(f"paper_x{scale:g}", LawSpeedConfig("paper", float(scale))) for scale in sorted(bench.tuning.gain_scales)]
    return [(label.replace(".", "_"), speed) for label, speed in found] + [("fastest", LawSpeedConfig("fastest", 1.0))]


def tuning_sweep(bench: BenchmarkConfig, folder: Path, law: str, speed: LawSpeedConfig) -> SweepConfig:
    """The sweep of one law and candidate on the tuning starts, under the budget."""
    return SweepConfig(
        base=str((folder / bench.random.base).resolve()),
        trials=bench.tuning.starts,
        seed=bench.tuning.seed,
        laws=[law],
        duration=bench.duration,
        stop_error=bench.stop_error,
        settle_time=bench.settle_time,
        start=bench.random.start,
        budget=bench.budget,
        law_speeds={law: speed},
    )


def tuning_parts(bench: BenchmarkConfig, folder: Path, laws=None) -> list[Part]:
    """--tune's sweeps: one for each law (the file's, or `laws`) and candidate."""
    return [
        Part(f"tune-{law}-{label}", tuning_sweep(bench, folder, law, speed), None, TUNING, label)
        for law in (laws or bench.laws)
        for label, speed in candidates(bench)
    ]


def benchmark_starts(bench: BenchmarkConfig, folder: Path) -> list[np.ndarray]:
    """The benchmark's random starts and the tuning starts, as [R_WC | p_WC] (3, 4) each."""
    from drake_vs.scenario.checks import load_scenario

    base = load_scenario((folder / bench.random.base).resolve())
    random = SweepConfig(trials=max(bench.random.starts, 1), seed=bench.seed, start=bench.random.start)
    tuning = SweepConfig(trials=bench.tuning.starts, seed=bench.tuning.seed, start=bench.random.start)
    draw = lambda sweep, k: sample_start(base, sweep, k).GetAsMatrix34()  # noqa: E731
    return [draw(random, k) for k in range(bench.random.starts)], [draw(tuning, k) for k in range(tuning.trials)]


def _figures(rows: list[dict], duration: float) -> tuple[int, int, float]:
    """(successes, runs with every point kept, median time to converge [s], a run that did
    not converge counted as the duration)."""
    success = sum(r["converged"] == "True" and r["fov_kept"] == "True" for r in rows)
    kept = sum(r["fov_kept"] == "True" for r in rows)
    times = [float(r["time_to_converge"]) if r["converged"] == "True" else duration for r in rows]
    return success, kept, float(np.median(times)) if times else np.inf


def choose(figures: dict[str, tuple[int, int, float]]) -> str:
    """The rule: of the candidates' (successes, kept, median time) in preference order, the
    first one (the baseline paper_x1 among them) that qualifies with the least time."""
    baseline = figures["paper_x1"]
    qualified = [
        label for label, (success, kept, _) in figures.items() if success >= baseline[0] and kept >= baseline[1]
    ]
    return min(qualified, key=lambda label: figures[label][2])  # min keeps the first among equals


def run_tuning(bench_path, out, executor, laws=None, progress=None, health=None, command="") -> dict[str, str]:
    """Runs --tune's sweeps into out/sweeps/ (resumable), then writes out/tuned.yaml and
    out/TUNING.md; returns each law's chosen candidate."""
    from drake_vs.benchmark import load_benchmark

    bench_path, out = Path(bench_path), Path(out)
    check_benchmark(bench_path, out, laws=laws, tune=True)
    out.mkdir(parents=True, exist_ok=True)
    with sweep_lock(out):
        checked = check_benchmark(bench_path, out, laws=laws, tune=True)
        found = run_parts(out, checked, executor, progress, health, command)
        bench = load_benchmark(bench_path)
        figures: dict[str, dict[str, tuple]] = {}
        for part in found:
            law = part.sweep.laws[0]
            rows = read_table(out / "sweeps" / part.name / "results.csv")
            figures.setdefault(law, {})[part.variant] = _figures(rows, bench.duration)
        chosen = {law: choose(by_candidate) for law, by_candidate in figures.items()}
        speeds = dict(candidates(bench))
        tuned = TunedConfig(laws={law: speeds[label] for law, label in chosen.items()})
        text = f"{TUNED_MARK}\n# Made by `{command}`.\n" + yaml_dump_typed(tuned)
        write_file_atomically(out / "tuned.yaml", lambda f: f.write(text))
        report = tuning_markdown(figures, chosen, bench, command)
        write_file_atomically(out / "TUNING.md", lambda f: f.write(report))
    return chosen


def tuning_markdown(figures: dict, chosen: dict[str, str], bench: BenchmarkConfig, command: str) -> str:
    """TUNING.md: the rule, and every law's candidates with their figures, the chosen one
    in bold."""
    budget = bench.budget
    said = f"|ω| ≤ {budget.max_twist[0]:g} rad/s, |v| ≤ {budget.max_twist[1]:g} m/s" if budget else "each base's own"
    lines = [
        TUNING_TITLE,
        "",
        f"Made by `{command}`, on {bench.tuning.starts} random starts of seed {bench.tuning.seed} (the benchmark's "
        f"are of seed {bench.seed}), under the budget {said}. The rule: a candidate qualifies when it succeeds on "
        "at least as many starts as the law's own gains (paper_x1) and keeps every point on at least as many; the "
        "chosen one, in bold, has the least median time to converge (a run that did not converge counts as the "
        f"duration, {bench.duration:g} s), the gentler among equals.",
        "",
        "| law | candidate | success | every point kept | median time to converge (s) |",
        "|---|---|---|---|---|",
    ]
    for law, by_candidate in figures.items():
        for label, (success, kept, time) in by_candidate.items():
            cells = [label, f"{success}/{bench.tuning.starts}", f"{kept}/{bench.tuning.starts}", f"{time:.1f}"]
            if label == chosen[law]:
                cells = [f"**{cell}**" for cell in cells]
            lines.append(f"| {law} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
