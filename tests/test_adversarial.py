"""Trying to break runs and sweeps as a user or a script would: each failure mode found
gets a test here. Bad input is one line on stderr and exit status 2; nothing is lost,
mixed, half-written or written through a planted symlink."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT, stopped_run
from matplotlib.figure import Figure

from drake_vs.results.png import save_png
from drake_vs.results.table import read_table
from drake_vs.sweep import sweep_lock

SIMULATE = ROOT / "diagrams" / "simulate.py"
SWEEP = ROOT / "diagrams" / "sweep.py"
EXAMPLE2 = (DIAGRAMS / "example2.yaml").read_text()
TINY_SWEEP = f"""
base: {DIAGRAMS / "example2.yaml"}
trials: 3
seed: 3
laws: [pbvs]
duration: 2
settle_time: 0.5
"""


def run(script, *args, timeout=300, **kwargs):
    return subprocess.run(
        [sys.executable, str(script), *map(str, args)], capture_output=True, text=True, timeout=timeout, **kwargs
    )


def assert_one_line(result, expected, status=2):
    assert result.returncode == status, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert expected.lower() in lines[0].lower(), lines[0]


def files_of(folder: Path) -> dict:
    """Every file under folder (symlinks not followed) and its bytes."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def tiny_sweep(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY_SWEEP)
    return path


@pytest.fixture
def swept(tiny_sweep, tmp_path):
    """A finished tiny sweep's folder."""
    out = tmp_path / "swept"
    assert run(SWEEP, tiny_sweep, "--out", out).returncode == 0
    return out


# Sweeps


def test_1_a_different_sweep_into_the_same_out_is_refused(swept, tmp_path):
    before = files_of(swept)
    other = tmp_path / "other.yaml"
    other.write_text(TINY_SWEEP.replace("seed: 3", "seed: 4").replace("duration: 2", "duration: 3"))
    assert_one_line(run(SWEEP, other, "--out", swept), "another sweep's trials")
    assert_one_line(run(SWEEP, DIAGRAMS / "sweep_calibration.yaml", "--trials", 1, "--out", swept), "another sweep")
    assert files_of(swept) == before
    # The same sweep, under another file name, resumes: nothing to run, nothing lost.
    renamed = tmp_path / "renamed.yaml"
    renamed.write_text(TINY_SWEEP)
    assert run(SWEEP, renamed, "--out", swept).returncode == 0
    assert len(read_table(swept / "results.csv")) == 3


def test_2_a_second_sweep_into_a_locked_out_exits_at_once(tiny_sweep, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with sweep_lock(out):  # another sweep is writing here
        start = time.monotonic()
        result = run(SWEEP, tiny_sweep, "--out", out)
        assert time.monotonic() - start < 60
    assert_one_line(result, "another sweep is writing")
    assert not (out / "results.csv").exists()


def _corrupt(text: str, case: str) -> bytes:
    lines = text.splitlines(keepends=True)
    return {
        "a row of x": (text + ",".join(["x"] * 21) + "\n").encode(),
        "binary bytes": text.encode() + b"\x89PNG\xff\xfe\x00\n",
        "a non-numeric value": "".join(lines[:2] + [re.sub(r",True,", ",maybe,", lines[2], count=1)]).encode(),
        "a duplicated row": (text + lines[-1]).encode(),
    }[case]


@pytest.mark.parametrize("case", ["a row of x", "binary bytes", "a non-numeric value", "a duplicated row"])
def test_3_a_corrupt_table_is_one_line_naming_the_line_and_left_untouched(swept, tiny_sweep, case):
    table = swept / "results.csv"
    table.write_bytes(_corrupt(table.read_text(), case))
    before = table.read_bytes()
    result = run(SWEEP, tiny_sweep, "--out", swept)
    assert_one_line(result, "results.csv line")
    assert table.read_bytes() == before


def test_3_a_torn_last_row_is_dropped_and_rerun(swept, tiny_sweep):
    table = swept / "results.csv"
    complete = table.read_text()
    table.write_text(complete[: complete.rindex("\n", 0, -1) + 1 + 12])  # the last row cut after 12 characters
    assert run(SWEEP, tiny_sweep, "--out", swept).returncode == 0
    assert len(read_table(table)) == 3


@pytest.mark.parametrize(
    "change, expected",
    [
        (("duration: 2", "duration: -1"), "duration must be positive"),
        (("laws: [pbvs]", "laws: [pbvs]\npixel_noise: [.nan]"), "not a finite number"),
        (("laws: [pbvs]", "laws: [pbvs]\nstart: {distance: [0.01, 0.02]}"), "no feasible start"),
        (("settle_time: 0.5", "settle_time: -1"), "settle_time"),
        (("seed: 3", "seed: -1"), "seed must be non-negative"),
        (("laws: [pbvs]", "laws: [pbvs, pbvs]"), "twice"),
        (("laws: [pbvs]", "laws: [pbvs]\npixel_noise: [0.0, 0.0]"), "twice"),
        (("trials: 3", "trials: 1000000000"), "trials must be in"),
        (("laws: [pbvs]", "laws: [pbvs]\npixel_noise: [1.0e+200]"), "at most 1e+06"),
    ],
)
def test_4_sweep_values_and_overrides_are_checked_before_any_worker_starts(tmp_path, change, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(TINY_SWEEP.replace(*change))
    out = tmp_path / "out"
    assert_one_line(run(SWEEP, path, "--out", out), expected)
    assert not out.exists()


def test_5_a_scheduler_address_that_is_not_dask_is_one_line_within_the_timeout(tiny_sweep, tmp_path):
    server = subprocess.Popen([sys.executable, "-m", "http.server", "0", "--bind", "127.0.0.1"], stdout=subprocess.PIPE)
    try:
        port = None
        while port is None:  # "Serving HTTP on 127.0.0.1 port N ..."
            port = re.search(rb"port (\d+)", server.stdout.readline())
        start = time.monotonic()
        result = run(
            SWEEP,
            tiny_sweep,
            "--out",
            tmp_path / "out",
            "--scheduler",
            f"tcp://127.0.0.1:{port.group(1).decode()}",
            "--scheduler-timeout",
            2,
            timeout=60,
        )
        assert time.monotonic() - start < 40
    finally:
        server.kill()
    assert_one_line(result, "cannot reach a Dask scheduler")


# Runs


def test_6_a_run_replaces_the_earlier_results_as_a_whole(tmp_path):
    out = tmp_path / "out"
    assert run(SIMULATE, "--duration", 1, "--out", out).returncode == 0
    save_png(Figure(), out / "figures" / "stale.png")  # a figure an earlier version drew
    assert run(SIMULATE, "--duration", 2, "--out", out).returncode == 0
    assert not (out / "figures" / "stale.png").exists()
    assert len(np.load(out / "trajectory.npz")["time"]) == 40
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging left beside it


def test_6_a_failure_while_writing_leaves_the_earlier_results_whole(tmp_path, monkeypatch):
    from drake_vs.diagram import simulate
    from drake_vs.results import writing
    from drake_vs.results.summary import summarize
    from drake_vs.scenario import load_scenario

    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    scenario.simulation.duration = 1.0
    trajectory = simulate(scenario)
    out = tmp_path / "out"
    writing.write_results(out, trajectory, summarize(trajectory, scenario), scenario)
    before = files_of(out)

    def crash(trajectory, scenario, folder):
        (folder / "velocities.png").write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writing, "save_figures", crash)
    with pytest.raises(OSError):
        writing.write_results(out, trajectory, summarize(trajectory, scenario), scenario)
    assert files_of(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_7_planted_symlinks_are_never_followed(tmp_path, tiny_sweep):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    # --record: a symlink at the record's path is refused; one at the old staging name
    # is not followed
    record = tmp_path / "rec.html"
    record.symlink_to(victim)
    assert_one_line(run(SIMULATE, "--duration", 0.5, "--out", tmp_path / "run", "--record", record), "symbolic link")
    record.unlink()
    (tmp_path / ".rec.html.partial").symlink_to(victim)
    assert run(SIMULATE, "--duration", 0.5, "--out", tmp_path / "run", "--record", record).returncode == 0
    assert victim.read_text() == "precious"
    assert not record.is_symlink() and "<html" in record.read_text().lower()
    # --out holding a planted figures -> elsewhere
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    planted = tmp_path / "planted"
    planted.mkdir()
    (planted / "figures").symlink_to(elsewhere)
    assert_one_line(run(SIMULATE, "--duration", 0.5, "--out", planted), "not a run's result")
    assert not any(elsewhere.iterdir())
    # a sweep whose table is a planted symlink
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "results.csv").symlink_to(victim)
    assert_one_line(run(SWEEP, tiny_sweep, "--out", out), "symbolic link")
    assert victim.read_text() == "precious"


def _dead_pid() -> int:
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


def test_8_sigterm_writes_nothing_and_stale_staging_is_removed(tmp_path):
    out = tmp_path / "out"
    status, stderr = stopped_run(SIMULATE, "--duration", 5000, "--out", out, signum=signal.SIGTERM, after=4.0)
    assert status == 143, stderr
    assert stderr.strip().splitlines() == ["drake-vs-simulate: terminated; no results written"]
    assert not out.exists() and not any(tmp_path.iterdir())
    # A staging folder of a process killed outright is removed by the next run; one of a
    # live process (this one) is left alone.
    stale = tmp_path / f".out.staging-{_dead_pid()}-abc123"
    live = tmp_path / f".out.staging-{os.getpid()}-def456"
    for folder in (stale, live):
        folder.mkdir()
        (folder / "summary.json").write_text("{}")
    assert run(SIMULATE, "--duration", 0.5, "--out", out).returncode == 0
    assert not stale.exists() and live.exists()


@pytest.mark.parametrize(
    "change, expected",
    [(("duration: 150 ", "duration: 1.0e+5 "), "control ticks"), (("period: 0.05 ", "period: 1e-6 "), "control ticks")],
)
def test_9_runs_beyond_the_documented_bounds_are_refused(tmp_path, change, expected):
    path = tmp_path / "long.yaml"
    assert change[0] in EXAMPLE2
    path.write_text(EXAMPLE2.replace(*change))
    start = time.monotonic()
    assert_one_line(run(SIMULATE, path, "--out", tmp_path / "out"), expected)
    assert time.monotonic() - start < 60
    assert not (tmp_path / "out").exists()


RAGGED_K = EXAMPLE2.replace("K: [[320, 0, 160], [0, 200, 100], [0, 0, 1]]", "K: [[320, 0, 160], [0, 200], [0, 0, 1]]")
HUGE_ROTATION = re.sub(r"  rotation: \[0\.31[^\]]*\]", "  rotation: [5.0e+4, 5.0e+4, 0]", EXAMPLE2, count=1)


@pytest.mark.parametrize(
    "text, args, expected",
    [
        (RAGGED_K, (), "camera.K must be a 3x3 matrix"),
        (HUGE_ROTATION, (), "initial_camera.rotation has norm"),
        (EXAMPLE2, ("--duration", 0.01), "shorter than one control period"),
        (EXAMPLE2.replace("duration: 150 ", "duration: 0.02 "), (), "shorter than one control period"),
        ("", (), "empty scenario file"),
        ("camera:\n  width: 320\n   height: [1, 2\n", (), "line 3"),
    ],
    ids=["ragged K", "huge rotation", "--duration 0.01", "short duration", "empty file", "YAML syntax error"],
)
def test_10_bad_input_is_one_line_not_a_traceback(tmp_path, text, args, expected):
    assert text != EXAMPLE2 or args
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert_one_line(run(SIMULATE, path, *args, "--out", tmp_path / "out"), expected)
    assert not (tmp_path / "out").exists()


def test_11_an_interrupted_run_leaves_nothing(tmp_path):
    out = tmp_path / "new" / "nested" / "out"
    status, stderr = stopped_run(SIMULATE, "--duration", 5000, "--out", out, signum=signal.SIGINT, after=5.0)
    assert status == 130, stderr
    assert not any(tmp_path.iterdir())


def test_11_an_interrupt_while_the_results_are_written_leaves_nothing(tmp_path, monkeypatch):
    """The interrupt lands after the figures were drawn: before_commit cancels, and the
    folders made for --out are removed again."""
    from drake_vs.diagram import simulate
    from drake_vs.results.summary import summarize
    from drake_vs.results.writing import write_results
    from drake_vs.scenario import load_scenario

    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    scenario.simulation.duration = 1.0
    trajectory = simulate(scenario)

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_results(tmp_path / "a" / "b", trajectory, summarize(trajectory, scenario), scenario, interrupted)
    assert not any(tmp_path.iterdir())


# Found by a second, hostile round (each once a traceback, a loss, or a hang)

ARM1 = (DIAGRAMS / "arm_example1.yaml").read_text()


@pytest.mark.parametrize(
    "text, args, expected",
    [
        (EXAMPLE2.replace("  pixel_noise: 0.0", "  pixel_noise: 1.0e+155"), (), "at most 1e+06"),
        (EXAMPLE2.replace("rotation: 0.1, translation", "rotation: 1.0e+200, translation"), (), "gains.rotation"),
        (EXAMPLE2.replace("period: 0.05 ", "period: 1.0e+300 "), (), "controller.period"),
        (EXAMPLE2.replace("[-0.6, -0.1, 1.5]", "[0, 0, 1.0e+308]"), (), "initial_camera.position[2]"),
        ("camera:\0\n", (), "invalid YAML"),
        (ARM1.replace("discrete_contact_approximation: sap", "discrete_contact_approximation: bogus"), (), "bogus"),
        (ARM1.replace("    time_step: 0.025 ", "    time_step: 1.0e-7 "), ("--duration", 0.1), "plant steps"),
    ],
    ids=["huge noise", "huge gain", "huge period", "huge position", "NUL byte", "contact model", "tiny plant step"],
)
def test_numbers_beyond_any_scenario_are_one_line(tmp_path, text, args, expected):
    assert text not in (EXAMPLE2, ARM1)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    start = time.monotonic()
    assert_one_line(run(SIMULATE, path, *args, "--out", tmp_path / "out"), expected)
    assert time.monotonic() - start < 60
    assert not (tmp_path / "out").exists()


def test_too_many_target_points_are_refused(tmp_path):
    points = np.random.default_rng(0).uniform([-0.2, -0.15, 0.7], [0.2, 0.15, 1.0], (5000, 3))
    text = re.sub(r"  points:\n(    - .*\n)+", "  points: " + str(points.tolist()) + "\n", EXAMPLE2)
    path = tmp_path / "many.yaml"
    path.write_text(text)
    assert_one_line(run(SIMULATE, path, "--out", tmp_path / "out"), "at most 4096")


def test_user_files_inside_an_earlier_results_folder_are_never_swapped_away(tmp_path):
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "thesis.tex").write_text("months of work")
    assert_one_line(run(SIMULATE, "--duration", 1, "--out", out), "figures/thesis.tex")
    assert (out / "figures" / "thesis.tex").read_text() == "months of work"


@pytest.mark.parametrize("where", ["the out folder", "inside it", "an unwritable place"])
def test_a_replay_that_cannot_be_written_leaves_the_earlier_results(tmp_path, where):
    out = tmp_path / "out"
    assert run(SIMULATE, "--duration", 1, "--out", out).returncode == 0
    before = files_of(out)
    record = {"the out folder": out, "inside it": out / "rec.html", "an unwritable place": "/proc/rec.html"}[where]
    result = run(SIMULATE, "--duration", 2, "--out", out, "--record", record)
    assert_one_line(result, "replay")
    assert files_of(out) == before


def test_a_path_with_a_newline_is_one_line(tmp_path):
    assert_one_line(run(SIMULATE, tmp_path / "no\nsuch.yaml", "--out", tmp_path / "out"), "cannot read")


@pytest.mark.parametrize(
    "args, expected",
    [
        (("--workers", 100000), "at most 256"),
        (("--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", 1e12), "at most"),
    ],
)
def test_sweep_arguments_beyond_reason_are_one_line(tiny_sweep, tmp_path, args, expected):
    assert_one_line(run(SWEEP, tiny_sweep, "--out", tmp_path / "out", *args), expected)


def _replace_field(text: str, line: int, column: int, value: str) -> str:
    lines = text.splitlines(keepends=True)
    fields = lines[line].rstrip("\n").split(",")
    fields[column] = value
    lines[line] = ",".join(fields) + "\n"
    return "".join(lines)


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda t: _replace_field(t, 1, 0, "²"), "not an integer"),
        (lambda t: _replace_field(t, 1, 0, "50"), "not in this sweep"),
        (lambda t: _replace_field(t, 1, 1, "ibvs"), "not in this sweep"),
        (lambda t: _replace_field(t, 1, 2, "inf"), "not a finite number"),
        (lambda t: t + "x" * 200_000 + "\n", "characters"),
        (lambda t: t + "1,pbvs," + "9" * 200_000, "characters"),
    ],
    ids=["superscript digit", "trial beyond the sweep", "law not swept", "infinite value", "long line", "long torn"],
)
def test_rows_that_do_not_belong_to_the_sweep_are_one_line(swept, tiny_sweep, edit, expected):
    table = swept / "results.csv"
    table.write_text(edit(table.read_text()))
    before = table.read_bytes()
    assert_one_line(run(SWEEP, tiny_sweep, "--out", swept), expected)
    assert table.read_bytes() == before


def test_an_output_folder_of_the_wrong_kinds_is_refused_before_any_trial(swept, tiny_sweep):
    (swept / "resolved_sweep.yaml").write_bytes(b"\xff\xfe")
    assert_one_line(run(SWEEP, tiny_sweep, "--out", swept), "another sweep's trials")
    (swept / "report.md").unlink()
    (swept / "report.md").mkdir()
    assert_one_line(run(SWEEP, tiny_sweep, "--out", swept), "report.md is not a file")


def test_a_staged_file_of_a_killed_process_is_removed_by_the_next_write(tmp_path):
    from drake_vs.results.writing import write_file_atomically

    stale = tmp_path / f".report.md.staging-{_dead_pid()}-abc"
    live = tmp_path / f".report.md.staging-{os.getpid()}-def"
    stale.write_text("half")
    live.write_text("being written")
    write_file_atomically(tmp_path / "report.md", lambda f: f.write("whole"))
    assert (tmp_path / "report.md").read_text() == "whole"
    assert not stale.exists() and live.exists()
