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
    """Interrupted while it simulates: the kernels are compiled (and cached) first, so that
    a fresh checkout's first compile, about a minute, is not what the signal lands in."""
    from drake_vs.diagram import simulate
    from drake_vs.scenario import load_scenario

    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    scenario.simulation.duration = 1.0
    simulate(scenario)
    out = tmp_path / "new" / "nested" / "out"
    status, stderr = stopped_run(SIMULATE, "--duration", 5000, "--out", out, signum=signal.SIGINT, after=5.0)
    assert status == 130, stderr
    assert not any(tmp_path.iterdir())


def test_11_a_stop_requested_before_the_first_tick_ends_the_run_after_one():
    """A signal that lands while the Diagram is built (the stop already requested when the
    simulation starts) once made simulate fail on an empty log: it simulates one tick."""
    from drake_vs.diagram import simulate
    from drake_vs.scenario import load_scenario

    trajectory = simulate(load_scenario(DIAGRAMS / "example2.yaml"), should_stop=lambda: True)
    assert len(trajectory.time) == 1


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


# A third hostile round, numbered as its issue: each once a loss, a crash, a hang, a
# traceback, or a setting silently dropped.

RENDERED = (DIAGRAMS / "example2_rendered.yaml").read_text()
ARM7 = (DIAGRAMS / "arm7_example2.yaml").read_text()
COMPARE = ROOT / "diagrams" / "compare_laws.py"


def with_renderer(params: str) -> str:
    """The rendered Example 2 with camera.render.renderer_class set to `params`."""
    return RENDERED.replace("    renderer_name: vtk\n", f"    renderer_name: vtk\n    renderer_class: {params}\n")


def with_model(url: str) -> str:
    """The 7-DOF arm's scenario with its model file replaced by `url`."""
    return re.sub(r"file: package://drake_vs_models/arm7/arm7.urdf.*", f"file: {url}", ARM7)


def scenario_file(tmp_path, text: str, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "files",
    [
        {"report.md": "my notes", "figures/outcomes.png": "my figure"},
        {"figures/convergence_times.png": "mine"},
        {"resolved_sweep.yaml": "# sweep\nanother: one\n"},
        {"notes.txt": "months of work"},
    ],
    ids=["a report and a figure", "a figure alone", "another sweep's record", "a file of the user's"],
)
def test_r3_1_a_sweep_never_replaces_a_users_files_in_out(tiny_sweep, tmp_path, files):
    out = tmp_path / "out"
    for name, text in files.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    before = files_of(out)
    assert_one_line(run(SWEEP, tiny_sweep, "--out", out), "use another --out")
    assert files_of(out) == before


def test_r3_1_a_sweep_folder_with_a_users_file_added_is_refused_and_an_edited_report_too(swept, tiny_sweep):
    (swept / "figures" / "mine.png").write_bytes(b"not the sweep's")
    before = files_of(swept)
    assert_one_line(run(SWEEP, tiny_sweep, "--out", swept), "figures/mine.png")
    (swept / "figures" / "mine.png").unlink()
    (swept / "report.md").write_text("my notes on the sweep\n")
    assert_one_line(run(SWEEP, tiny_sweep, "--out", swept), "not a sweep's report")
    assert (swept / "report.md").read_text() == "my notes on the sweep\n"
    assert files_of(swept).keys() == before.keys() - {Path("figures/mine.png")}


def test_r3_2_record_refuses_anything_but_an_earlier_replay(tmp_path):
    victim = scenario_file(tmp_path, EXAMPLE2, "victim.yaml")
    assert_one_line(run(SIMULATE, victim, "--duration", 0.5, "--out", tmp_path / "a", "--record", victim), ".html")
    page = tmp_path / "page.html"
    page.write_text("<html>a page of my own</html>")
    assert_one_line(run(SIMULATE, victim, "--duration", 0.5, "--out", tmp_path / "a", "--record", page), "replay")
    assert victim.read_text() == EXAMPLE2 and page.read_text() == "<html>a page of my own</html>"
    assert not (tmp_path / "a").exists()
    replay = tmp_path / "replay.html"
    for out in ("b", "c"):  # a new replay, then an earlier one replaced
        assert run(SIMULATE, victim, "--duration", 0.5, "--out", tmp_path / out, "--record", replay).returncode == 0
    assert "Drake MeshCat" in replay.read_text()[:1024]


def test_r3_2_compare_refuses_to_overwrite_a_png_it_did_not_write(tmp_path):
    photo = tmp_path / "photo.png"
    photo.write_bytes(b"\x89PNG\r\n\x1a\n my photo")
    assert_one_line(run(COMPARE, "--duration", 0.5, "--out", photo), "not a figure of this command")
    assert photo.read_bytes() == b"\x89PNG\r\n\x1a\n my photo"


def test_r3_2_a_users_png_in_an_earlier_results_folder_is_not_swapped_away(tmp_path):
    out = tmp_path / "out"
    assert run(SIMULATE, "--duration", 0.5, "--out", out).returncode == 0
    (out / "figures" / "annotated.png").write_bytes(b"\x89PNG\r\n\x1a\n mine")
    assert_one_line(run(SIMULATE, "--duration", 0.5, "--out", out), "figures/annotated.png")
    assert (out / "figures" / "annotated.png").read_bytes() == b"\x89PNG\r\n\x1a\n mine"


def _swap_table_after(rows: int, change):
    """A progress callback that changes the table, once, after `rows` rows."""

    def progress(done, total):
        if done == rows and not progress.changed:
            progress.changed = True
            change()

    progress.changed = False
    return progress


@pytest.mark.parametrize("how", ["replaced by a copy", "removed"])
def test_r3_3_a_table_replaced_or_removed_mid_sweep_keeps_every_row(tmp_path, how):
    from concurrent.futures import ProcessPoolExecutor

    from drake_vs.sweep import run_sweep

    sweep = scenario_file(tmp_path, TINY_SWEEP.replace("trials: 3", "trials: 8"), "sweep.yaml")
    out = tmp_path / "out"
    table = out / "results.csv"

    def change():
        if how == "removed":
            table.unlink()
        else:  # an editor's save, a sync tool: a copy renamed onto the table
            (out / "copy").write_bytes(table.read_bytes())
            os.replace(out / "copy", table)

    with ProcessPoolExecutor(2) as executor:
        run_sweep(sweep, out, executor, progress=_swap_table_after(3, change))
    rows = read_table(table)
    assert sorted(int(row["trial"]) for row in rows) == list(range(8))


def test_r3_3_a_table_replaced_by_another_file_is_left_and_the_rows_are_recovered(tmp_path):
    from concurrent.futures import ProcessPoolExecutor

    from drake_vs.scenario import ScenarioError
    from drake_vs.sweep import run_sweep

    sweep = scenario_file(tmp_path, TINY_SWEEP.replace("trials: 3", "trials: 6"), "sweep.yaml")
    out = tmp_path / "out"

    def replace():
        (out / "other.csv").write_text("x\n")
        os.replace(out / "other.csv", out / "results.csv")

    with ProcessPoolExecutor(2) as executor, pytest.raises(ScenarioError, match="not its table"):
        run_sweep(sweep, out, executor, progress=_swap_table_after(2, replace))
    assert (out / "results.csv").read_text() == "x\n"
    (recovered,) = out.glob("results.recovered-*.csv")
    assert len(read_table(recovered)) >= 2


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            with_renderer("!RenderEngineVtkParams {environment_map: {texture: !EquirectangularMap {path: PATH}}}"),
            "not a PNG, JPEG or Radiance HDR image",
        ),
        (with_renderer("!RenderEngineVtkParams {cast_shadows: true, shadow_map_size: 1000000000}"), "shadow_map_size"),
        (with_model("file://SDF"), "includes itself"),
        (ARM7.replace("    discrete_contact_approximation: sap", "    stiction_tolerance: 0"), "stiction_tolerance"),
    ],
    ids=["environment map not an image", "huge shadow map", "SDF including itself", "stiction tolerance 0"],
)
def test_r3_4_settings_drake_crashes_on_are_one_line(tmp_path, text, expected):
    not_an_image = tmp_path / "sky.png"
    not_an_image.write_text("not an image")
    sdf = tmp_path / "loop.sdf"
    sdf.write_text(
        f'<?xml version="1.0"?>\n<sdf version="1.9"><model name="loop">'
        f"<include><uri>file://{sdf}</uri><name>again</name></include><link name='base'/></model></sdf>\n"
    )
    path = scenario_file(tmp_path, text.replace("PATH", str(not_an_image)).replace("file://SDF", f"file://{sdf}"))
    assert_one_line(run(SIMULATE, path, "--duration", 0.2, "--out", tmp_path / "out"), expected)
    assert not (tmp_path / "out").exists()


def test_r3_4_a_renderer_that_crashes_is_caught_in_a_child_process(tmp_path):
    """Beyond the settings checked by name: the renderer's first image is made in a
    child process, whose crash is one line."""
    from pydrake.geometry import EnvironmentMap, EquirectangularMap, RenderEngineVtkParams

    from drake_vs.carriers.renderer import check_renderer
    from drake_vs.scenario import ScenarioError, load_scenario

    not_an_image = tmp_path / "sky.png"
    not_an_image.write_text("not an image")
    scenario = load_scenario(DIAGRAMS / "example2_rendered.yaml")
    texture = EquirectangularMap(path=str(not_an_image))
    scenario.camera.render.renderer_class = RenderEngineVtkParams(environment_map=EnvironmentMap(texture=texture))
    with pytest.raises(ScenarioError, match="crashed on these settings"):
        check_renderer(scenario)


def _processes_of(parent: int) -> list[int]:
    return [
        int(pid) for pid in subprocess.run(["pgrep", "-P", str(parent)], capture_output=True, text=True).stdout.split()
    ]


def test_r3_5_two_ctrl_c_stop_a_sweep_within_seconds_keeping_its_rows(tmp_path):
    sweep = scenario_file(tmp_path, TINY_SWEEP.replace("trials: 3", "trials: 400").replace("duration: 2", ""), "s.yaml")
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, str(SWEEP), str(sweep), "--out", str(out)], stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not (out / "results.csv").exists() or len(read_table(out / "results.csv")) < 4:
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    workers = _processes_of(process.pid)
    process.send_signal(signal.SIGINT)
    time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    start = time.monotonic()
    _, stderr = process.communicate(timeout=60)
    assert time.monotonic() - start < 10
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip() and "trials" not in line[:7]]
    assert lines == [f"drake-vs-sweep: interrupted; finished trials are in {out / 'results.csv'}"], stderr
    assert len(read_table(out / "results.csv")) >= 4
    assert all(not Path(f"/proc/{pid}").exists() for pid in workers)  # no worker left running


def _dask_scheduler(tmp_path):
    """A Dask scheduler on a free port: (process, address)."""
    scheduler_file = tmp_path / "scheduler.json"
    dask = Path(sys.executable).with_name("dask")
    process = subprocess.Popen(
        [str(dask), "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not scheduler_file.exists():
        assert time.monotonic() < deadline
        time.sleep(0.2)
    import json

    time.sleep(0.5)
    return process, json.loads(scheduler_file.read_text())["address"]


def _dask_worker(address: str, importable: bool = True):
    """A Dask worker of one thread, without a nanny; one that cannot import drake_vs, as
    a worker where it is not installed."""
    hide = "" if importable else "import sys; sys.modules['drake_vs'] = None; "
    code = f"{hide}import sys; from distributed.cli.dask_worker import main; sys.exit(main())"
    arguments = [address, "--nthreads", "1", "--no-nanny", "--no-dashboard"]
    return subprocess.Popen(
        [sys.executable, "-c", code, *arguments], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def test_r3_6_a_dask_sweep_without_a_live_worker_says_so_within_the_timeout(tiny_sweep, tmp_path):
    scheduler, address = _dask_scheduler(tmp_path)
    worker = None
    try:
        start = time.monotonic()
        result = run(SWEEP, tiny_sweep, "--out", tmp_path / "a", "--scheduler", address, "--worker-timeout", 3)
        assert time.monotonic() - start < 40
        assert_one_line(result, "no Dask worker joined")
        worker = _dask_worker(address, importable=False)
        result = run(SWEEP, tiny_sweep, "--out", tmp_path / "b", "--scheduler", address, "--worker-timeout", 20)
        assert_one_line(result, "cannot import drake_vs")
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.kill()


def test_r3_6_a_scheduler_killed_mid_sweep_is_one_line_and_the_rows_stay(tmp_path):
    sweep = scenario_file(tmp_path, TINY_SWEEP.replace("trials: 3", "trials: 400"), "s.yaml")
    scheduler, address = _dask_scheduler(tmp_path)
    worker = _dask_worker(address)
    out = tmp_path / "out"
    try:
        process = subprocess.Popen(
            [sys.executable, str(SWEEP), str(sweep), "--out", str(out), "--scheduler", address],
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while not (out / "results.csv").exists() or len(read_table(out / "results.csv")) < 3:
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.2)
        scheduler.kill()
        _, stderr = process.communicate(timeout=60)
    finally:
        scheduler.kill()
        worker.kill()
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip() and "trials" not in line[:7]]
    assert process.returncode == 2 and len(lines) == 1 and "lost the Dask scheduler" in lines[0], stderr
    assert len(read_table(out / "results.csv")) >= 3


def test_r3_7_a_rendered_base_scenario_sweeps_on_two_workers(tmp_path):
    sweep = scenario_file(
        tmp_path,
        f"base: {DIAGRAMS / 'example2_rendered.yaml'}\ntrials: 2\nlaws: [switching, pbvs]\nduration: 0.5\n",
        "rendered.yaml",
    )
    result = run(SWEEP, sweep, "--out", tmp_path / "out", "--workers", 2, timeout=600)
    assert result.returncode == 0, result.stderr
    assert len(read_table(tmp_path / "out" / "results.csv")) == 4


def test_r3_8_directives_that_include_a_file_twice_per_level_are_refused_at_once(tmp_path):
    for level in range(18):
        nested = f"file://{tmp_path}/d{level + 1}.dmd.yaml"
        body = (
            f"- add_directives: {{file: {nested}}}\n" * 2
            if level < 17
            else "- add_frame: {name: f, X_PF: {base_frame: world}}\n"
        )
        (tmp_path / f"d{level}.dmd.yaml").write_text("directives:\n" + body)
    text = ARM7.replace(
        "  directives:\n", f"  directives:\n    - add_directives: {{file: file://{tmp_path}/d0.dmd.yaml}}\n"
    )
    start = time.monotonic()
    assert_one_line(run(SIMULATE, scenario_file(tmp_path, text), "--out", tmp_path / "out"), "loads")
    assert time.monotonic() - start < 30


def test_r3_8_an_alias_bomb_in_occlusions_is_refused_at_once(tmp_path):
    lines = ["  occlusions: &o0 [{start: 0.0, end: 1.0, points: [0]}]"]
    aliases = "\n".join(f"x{i}: &o{i} [" + ", ".join([f"*o{i - 1}"] * 9) + "]" for i in range(1, 9))
    text = EXAMPLE2.replace("  pixel_noise: 0.0            # px\n", lines[0] + "\n") + aliases + "\n"
    start = time.monotonic()
    assert_one_line(run(SIMULATE, scenario_file(tmp_path, text), "--out", tmp_path / "out"), "aliases")
    assert time.monotonic() - start < 30


LOADING_FOREVER = """
import sys, time
import drake_vs.scenario.checks as checks
load = checks.yaml_load_typed
def slow(**kwargs):
    print("loading", flush=True)
    time.sleep(600)
    return load(**kwargs)
checks.yaml_load_typed = slow
from drake_vs.simulate_cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_r3_8_signals_stop_a_scenario_that_loads_slowly(tmp_path, signum, status):
    process = subprocess.Popen(
        [sys.executable, "-c", LOADING_FOREVER, "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout.readline().strip() == "loading"
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=20)
    assert process.returncode == status and "no results written" in stderr and "Traceback" not in stderr


def test_r3_9_a_fifo_as_a_file_is_refused_at_once(tmp_path):
    fifo = tmp_path / "model.urdf"
    os.mkfifo(fifo)
    start = time.monotonic()
    assert_one_line(run(SIMULATE, fifo, "--out", tmp_path / "out"), "not a regular file")
    text = with_model(f"file://{fifo}")
    assert_one_line(run(SIMULATE, scenario_file(tmp_path, text), "--out", tmp_path / "out"), "not a regular file")
    assert time.monotonic() - start < 60


def test_a_mesh_beyond_the_file_bound_is_refused_before_drake_reads_it(tmp_path):
    from drake_vs.scenario.files import MAX_FILE_BYTES

    with open(tmp_path / "huge.obj", "wb") as f:
        f.truncate(32 * MAX_FILE_BYTES)  # 512 MiB, sparse: a renderer would parse it whole
    model = tmp_path / "model.urdf"
    mesh = '<visual><geometry><mesh filename="huge.obj"/></geometry></visual>'
    model.write_text(f'<robot name="r"><link name="l">{mesh}</link></robot>')
    text = with_model(f"file://{model}")
    start = time.monotonic()
    result = run(SIMULATE, scenario_file(tmp_path, text), "--out", tmp_path / "out")
    assert_one_line(result, f"huge.obj: mesh or texture file is {32 * MAX_FILE_BYTES:,} bytes; at most")
    assert time.monotonic() - start < 60


@pytest.mark.parametrize(
    "text, expected",
    [
        (RENDERED.replace("  marker_radius: 0.01 ", "  marker_radius: 1.0e-300 "), "marker_radius"),
        (with_renderer("!RenderEngineVtkParams {backend: GLX}"), "DISPLAY"),
        (with_renderer("!RenderEngineVtkParams {backend: Vulkan}"), "backend"),
        (
            with_renderer(
                "!RenderEngineVtkParams {environment_map: {texture: !EquirectangularMap {path: /no/sky.hdr}}}"
            ),
            "No such file",
        ),
        (with_renderer("!RenderEngineVtkParams {cast_shadows: true, shadow_map_size: 0}"), "shadow_map_size"),
    ],
    ids=["tiny marker", "GLX without a display", "unknown backend", "missing environment map", "shadow map of 0"],
)
@pytest.mark.parametrize("command", [SIMULATE, COMPARE])
def test_r3_10_rendered_settings_drake_refuses_late_are_one_line(tmp_path, monkeypatch, text, expected, command):
    monkeypatch.delenv("DISPLAY", raising=False)
    path = scenario_file(tmp_path, text)
    out = tmp_path / ("out" if command == SIMULATE else "out.png")
    assert_one_line(run(command, path, "--duration", 0.2, "--out", out), expected)
    assert not out.exists()


@pytest.mark.parametrize("command", [SIMULATE, COMPARE, SWEEP])
def test_r3_11_yaml_nested_a_thousand_levels_deep_is_one_line(tmp_path, command):
    path = scenario_file(tmp_path, "camera: " + "[" * 1200 + "]" * 1200 + "\n")
    out = tmp_path / ("out.png" if command == COMPARE else "out")
    assert_one_line(run(command, path, "--out", out), "nest")


def test_r3_11_yaml_nested_beyond_the_bound_is_one_line(tmp_path):
    path = scenario_file(tmp_path, "camera: " + "[" * 100 + "]" * 100 + "\n")
    assert_one_line(run(SIMULATE, path, "--out", tmp_path / "out"), "nested more than 32 levels")


UNSHARE = (
    subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0 if os.name == "posix" else False
)


@pytest.mark.skipif(not UNSHARE, reason="needs a mount namespace (unshare -m) for a read-only install")
def test_r3_12_commands_run_without_a_writable_home_or_install(tmp_path):
    """The package on a read-only file system and HOME on none: the kernels are cached in
    a private folder of TMPDIR, said once; the second run is silent and compiles nothing."""
    install = tmp_path / "install"
    subprocess.run(
        ["cp", "-r", str(ROOT / "drake_vs"), str(install / "drake_vs")], check=False, capture_output=True
    ) if install.mkdir() is None else None
    for cache in install.rglob("__pycache__"):
        subprocess.run(["rm", "-rf", str(cache)], check=True)
    (tmp_path / "tmp").mkdir()
    script = (
        f"mount --bind {install} {install} && mount -o remount,bind,ro {install} && cd {tmp_path} && "
        f"for run in 1 2; do {sys.executable} -m drake_vs.simulate_cli --duration 0.2 --out out$run; done"
    )
    env = os.environ | {"HOME": "/proc/no-home", "TMPDIR": str(tmp_path / "tmp"), "PYTHONPATH": str(install)}
    env.pop("XDG_CACHE_HOME", None), env.pop("NUMBA_CACHE_DIR", None), env.pop("MPLCONFIGDIR", None)
    result = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, env=env, timeout=900)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out1" / "summary.json").is_file() and (tmp_path / "out2" / "summary.json").is_file()
    lines = result.stderr.strip().splitlines()
    assert lines[0].startswith("drake_vs: nowhere else is writable; caches go in") and str(tmp_path / "tmp") in lines[0]
    assert lines.count(lines[0]) == 1 and sum("compiling" in line for line in lines) == 1, result.stderr
    assert not any("Matplotlib" in line or "Traceback" in line for line in lines), result.stderr
    assert oct(os.stat(tmp_path / "tmp" / f"drake_vs-cache-{os.getuid()}").st_mode & 0o777) == "0o700"


@pytest.mark.parametrize("command", [SIMULATE, SWEEP])
def test_r3_13_a_key_given_twice_is_one_line_naming_its_line(tmp_path, command):
    if command == SIMULATE:
        text = EXAMPLE2 + "controller:\n  law: pbvs\n"
        line = EXAMPLE2.count("\n") + 1
    else:
        text = TINY_SWEEP + "seed: 4\n"
        line = TINY_SWEEP.count("\n") + 1
    assert_one_line(run(command, scenario_file(tmp_path, text), "--out", tmp_path / "out"), f"line {line}: key")


def test_r3_14_a_sweep_keeps_the_occlusions_and_the_noise_of_its_base(tmp_path):
    from drake_vs.sweep import load_sweep, trial_scenario, trials

    hidden = EXAMPLE2.replace(
        "  pixel_noise: 0.0            # px\n",
        "  pixel_noise: 0.3\n  occlusions: [{start: 0.0, end: 1000.0, points: [0, 1, 2, 3, 4, 5, 6, 7]}]\n",
    )
    base = scenario_file(tmp_path, hidden, "base.yaml")
    sweep_path = scenario_file(tmp_path, f"base: {base}\ntrials: 2\nlaws: [switching]\nlost_points: [0, 1]\n", "s.yaml")
    sweep, bases = load_sweep(sweep_path)
    scenario = bases[""]
    assert sweep.pixel_noise == [0.3]
    for trial in trials(sweep):
        s = trial_scenario(scenario, sweep, trial)
        assert s.camera.pixel_noise == 0.3
        assert s.camera.occlusions[0].points == list(range(8)) and len(s.camera.occlusions) == 1 + trial.lost_points
    from drake_vs.sweep import run_trial

    row = run_trial(scenario, sweep, trials(sweep)[0])
    assert row["ticks_HOLD"] > 0 and row["ticks_S1"] + row["ticks_S2R"] + row["ticks_S2T"] + row["ticks_S3"] == 0


def test_r3_15_a_quoted_number_is_one_line(tmp_path):
    text = EXAMPLE2.replace("stop_error: 0.001 ", "stop_error: '0.001' ")
    assert_one_line(run(SIMULATE, scenario_file(tmp_path, text), "--out", tmp_path / "out"), "quoted")
    sweep = scenario_file(tmp_path, TINY_SWEEP.replace("duration: 2", 'duration: "2"'), "s.yaml")
    assert_one_line(run(SWEEP, sweep, "--out", tmp_path / "out"), "quoted")


def test_r3_15_the_lock_is_writable_by_the_group_under_a_group_umask(tiny_sweep, tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(
        ["sh", "-c", f"umask 002 && exec {sys.executable} {SWEEP} {tiny_sweep} --out {out}"], capture_output=True
    )
    assert result.returncode == 0, result.stderr
    assert oct((out / ".lock").stat().st_mode & 0o777) == "0o664"


@pytest.mark.parametrize("command", [SIMULATE, SWEEP])
def test_r3_15_an_out_path_through_folders_that_do_not_exist_leaves_none(tmp_path, tiny_sweep, command):
    (tmp_path / "mine.txt").write_text("the user's")  # the folder --out names holds a user's file
    arguments = [tiny_sweep] if command == SWEEP else ["--duration", 0.5]
    result = run(command, *arguments, "--out", "nothere/sub/../..", cwd=tmp_path)
    assert_one_line(result, "use another --out" if command == SWEEP else "not a run's result")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["mine.txt", tiny_sweep.name])


UR = (DIAGRAMS / "ur_example2.yaml").read_text()
# The UR-like arm's camera turned 0.3 rad about its y axis off the model's: a point leaves
# the true image at the start, though the model's camera sees them all.
UR_OFF_MOUNT = UR.replace(
    "  joint_damping: 400.0\n", "  joint_damping: 400.0\n  hand_eye_error: {rotation: [0, 0.3, 0]}\n"
)


def test_a_mount_error_that_hides_a_point_at_the_start_is_one_line(tmp_path):
    result = run(SIMULATE, scenario_file(tmp_path, UR_OFF_MOUNT), "--out", tmp_path / "out", "--duration", 0.5)
    assert_one_line(result, "is outside the image of the true initial camera (robot.hand_eye_error)")
    assert not (tmp_path / "out").exists()


def test_a_sweep_checks_its_starts_with_the_base_robots_own_mount_error():
    import dataclasses

    from drake_vs.scenario import ScenarioError, load_scenario
    from drake_vs.scenario.schema import HandEyeErrorConfig
    from drake_vs.sweep import SweepConfig, sample_start

    base = load_scenario(DIAGRAMS / "ur_example2.yaml")
    off = HandEyeErrorConfig(rotation=[0, 0.3, 0])
    base = dataclasses.replace(base, robot=dataclasses.replace(base.robot, hand_eye_error=off))
    sweep = SweepConfig(trials=1, starts=[base.initial_camera])  # at the sweep's hand_eye_error 0: the base's own
    with pytest.raises(ScenarioError, match=r"start 0: .* is outside the image of the camera"):
        sample_start(base, sweep, 0)
