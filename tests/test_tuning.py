"""One budget for every law and gains chosen by one rule (drake-vs-benchmark --tune): the
rule, its determinism, its starts apart from the benchmark's, and the shipped benchmark
running each law as the tuning chose."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import DIAGRAMS

from drake_vs.benchmark import load_benchmark, load_tuned, parts
from drake_vs.results.benchmark_report import _cell
from drake_vs.scenario.checks import ScenarioError
from drake_vs.sweep import LawSpeedConfig, load_sweep, trial_scenario, trials
from drake_vs.tuning import benchmark_starts, candidates, choose

BENCHMARK = DIAGRAMS / "benchmark.yaml"
SMALL = """laws: [switching, ibvs]
seed: 0
budget: {max_twist: [0.2, 0.1], max_acceleration: [2.0, 1.0]}
tasks:
  - {name: optical_axis_90, family: rotation about the optical axis, rotation_deg: 90, base: BASE}
random: {base: BASE, starts: 2}
tuning: {seed: 1, starts: 2, gain_scales: [1, 8]}
"""


def test_the_rule_takes_the_fastest_candidate_that_keeps_the_law_s_own_success():
    figures = {
        "paper_x1": (10, 12, 80.0),
        "paper_x8": (10, 12, 20.0),
        "paper_x32": (9, 12, 15.0),  # one success fewer: out
        "fastest": (10, 11, 12.0),  # a point lost more: out
    }
    assert choose(figures) == "paper_x8"
    assert choose({"paper_x1": (3, 3, 50.0), "fastest": (3, 3, 50.0)}) == "paper_x1"  # the gentler among equals
    labels = [label for label, _ in candidates(load_benchmark(BENCHMARK))]
    assert labels == ["paper_x1", "paper_x2", "paper_x4", "paper_x8", "paper_x16", "paper_x32", "fastest"]


def test_the_tuning_starts_are_not_the_benchmark_s():
    random, tuning = benchmark_starts(load_benchmark(BENCHMARK), DIAGRAMS)
    assert len(random) == 300 and len(tuning) == 12
    gaps = [np.abs(a - b).max() for a in random for b in tuning]
    assert min(gaps) > 1e-3


def _tune(folder, tmp_path):
    bench = tmp_path / "bench.yaml"
    bench.write_text(SMALL.replace("BASE", str(DIAGRAMS / "example2.yaml")))
    return subprocess.run(
        [sys.executable, "-m", "drake_vs.benchmark_cli", bench, "--tune", "--out", tmp_path / folder],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_tune_is_deterministic_and_writes_the_file_a_benchmark_names(tmp_path):
    first, second = _tune("a", tmp_path), _tune("b", tmp_path)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    chosen = [load_tuned(tmp_path / folder / "tuned.yaml").laws for folder in ("a", "b")]
    assert chosen[0] == chosen[1] and set(chosen[0]) == {"switching", "ibvs"}
    tables = [(tmp_path / folder / "TUNING.md").read_text().split("\n", 3)[3] for folder in ("a", "b")]
    assert tables[0] == tables[1]  # every candidate's figures, the same
    # A benchmark that names it runs each law so.
    bench = load_benchmark(tmp_path / "bench.yaml")
    bench.tuned = str(tmp_path / "a" / "tuned.yaml")
    for part in parts(bench, tmp_path):
        assert part.sweep.law_speeds == chosen[0] and part.sweep.budget.max_twist == [0.2, 0.1]


def test_the_shipped_benchmark_runs_every_law_under_one_budget_at_its_tuned_speed():
    bench = load_benchmark(BENCHMARK)
    tuned = load_tuned(DIAGRAMS / bench.tuned).laws
    assert set(tuned) == set(bench.laws)
    for part in parts(bench, DIAGRAMS):
        assert part.sweep.budget == bench.budget and part.sweep.law_speeds == tuned
    sweep, bases = load_sweep(DIAGRAMS / "sweep_global.yaml")
    sweep.budget, sweep.law_speeds = (
        bench.budget,
        {"ibvs": LawSpeedConfig("paper", 8.0), "switching": tuned["switching"]},
    )
    by_law = {trial.law: trial for trial in trials(sweep) if trial.index == 0}
    ibvs = trial_scenario(bases[""], sweep, by_law["ibvs"]).controller
    assert ibvs.max_twist == [0.2, 0.1] and ibvs.speed == "paper" and ibvs.gains.image == pytest.approx(0.8)
    assert trial_scenario(bases[""], sweep, by_law["switching"]).controller.speed == "fastest"
    cbf = trial_scenario(bases[""], sweep, by_law["cbf"]).controller  # not listed: the base's own speed
    assert cbf.speed == "paper" and cbf.gains.rotation == pytest.approx(0.1) and cbf.max_twist == [0.2, 0.1]


@pytest.mark.parametrize(
    "text, expected",
    [
        ("laws: {switching: {speed: lightning}}", "speed must be one of paper, fastest"),
        ("laws: {switching: {gain_scale: 0}}", "gain_scale in (0, 1000]"),
        ("laws: {switching: {speed: fastest, gains: 3}}", "invalid file of tuned speeds"),
    ],
)
def test_a_bad_file_of_tuned_speeds_is_one_line(tmp_path, text, expected):
    (tmp_path / "tuned.yaml").write_text(text)
    bench = tmp_path / "bench.yaml"
    bench.write_text(SMALL.replace("BASE", str(DIAGRAMS / "example2.yaml")) + "tuned: tuned.yaml\n")
    result = subprocess.run(
        [sys.executable, "-m", "drake_vs.benchmark_cli", bench, "--out", tmp_path / "out"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert expected in result.stderr and "Traceback" not in result.stderr


def test_a_bad_budget_or_tuning_section_is_one_line(tmp_path):
    for extra, expected in (
        ("tuning: {seed: 0}\n", "not the benchmark's seed"),
        ("tuning: {gain_scales: [2, 4]}\n", "with 1 among them"),
    ):
        text = SMALL.replace("BASE", str(DIAGRAMS / "example2.yaml")).replace(
            "tuning: {seed: 1, starts: 2, gain_scales: [1, 8]}\n", extra
        )
        (tmp_path / "b.yaml").write_text(text)
        with pytest.raises(ScenarioError, match=expected.replace("(", r"\(").replace(")", r"\)")):
            load_benchmark(tmp_path / "b.yaml")


def test_a_table_tells_held_from_moving_and_not_converged():
    row = {"min_margin_px": "12.0", "fov_kept": "True", "robot_status": "", "converged": "False"}
    assert _cell({**row, "end_mode": "HOLD"}) == "held (12 px)"
    assert _cell({**row, "end_mode": "S1"}) == "no conv. (12 px)"
