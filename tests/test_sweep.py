"""Monte Carlo sweeps: the sampler, the perturbations, resuming, and Dask against processes."""

import csv
import math
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT
from pydrake.common.yaml import yaml_dump_typed

from drake_vs.core.camera import project
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.report import leaders, markdown_table
from drake_vs.results.table import COLUMNS, EARLIER_COLUMNS, read_table
from drake_vs.scenario import servo_spec
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.quantities import image_bands, intrinsics_estimate, target_points, true_intrinsics
from drake_vs.sweep import Trial, load_sweep, run_sweep, run_trial, run_trial_of_text, sample_start, trial_scenario

SMALL_SWEEP = f"""
base: {DIAGRAMS / "example2.yaml"}
trials: 10
seed: 3
laws: [switching, pbvs]
duration: 15
"""


@pytest.fixture
def small_sweep(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(SMALL_SWEEP)
    return path


def _without_wall_time(rows):
    return [{k: v for k, v in row.items() if k not in ("wall_time", "wall_time_per_tick")} for row in rows]


def test_sampled_starts_are_feasible_and_reproducible():
    sweep, bases = load_sweep(DIAGRAMS / "sweep_global.yaml")
    base = bases[""]
    bands = image_bands(base)
    angles = []
    for index in range(60):
        X_WC = sample_start(base, sweep, index)
        pixels, depths = project(target_points(base), X_WC, true_intrinsics(base))
        assert np.all(depths > 0)
        assert np.all(bands.distances(pixels) >= 0)
        angles.append(X_WC.rotation().ToAngleAxis().angle())
    np.testing.assert_array_equal(
        sample_start(base, sweep, 7).GetAsMatrix4(), sample_start(base, sweep, 7).GetAsMatrix4()
    )
    assert max(angles) > np.radians(150)  # the starts reach large rotations


def test_intrinsics_errors_stay_within_the_bound():
    sweep, bases = load_sweep(DIAGRAMS / "sweep_calibration.yaml")
    base = bases[""]
    K = true_intrinsics(base)
    for index in range(20):
        K_hat = intrinsics_estimate(trial_scenario(base, sweep, Trial(index, "switching", 0.1, 0.0, 0)))
        ratios = K_hat[[0, 1, 0, 1], [0, 1, 2, 2]] / K[[0, 1, 0, 1], [0, 1, 2, 2]]
        assert np.all(np.abs(ratios - 1) <= 0.1) and np.any(ratios != 1)


def test_a_trial_that_loses_too_many_points_holds_a_zero_twist(small_sweep):
    """Three of 8 points hidden for 3 s from t = 5 s, five left: fewer than the estimate
    goes on with (MIN_TRACKED_POINTS); the servo goes on from its prediction for the frame
    timeout, then holds a zero twist until they are back."""
    sweep, bases = load_sweep(small_sweep)
    base = bases[""]
    trial = Trial(0, "switching", lost_points=3)
    scenario = trial_scenario(base, sweep, trial)
    trajectory = simulate(scenario)
    timeout = servo_spec(scenario).frame_timeout * scenario.controller.period
    hidden = (trajectory.time >= 5.0 + timeout + 0.01) & (trajectory.time < 8.0)
    assert np.all(trajectory.state[hidden] == Mode.HOLD)
    np.testing.assert_array_equal(trajectory.omega[hidden], 0.0)
    np.testing.assert_array_equal(trajectory.v[hidden], 0.0)
    assert np.any(trajectory.state[trajectory.time >= 8.0] != Mode.HOLD)  # it resumes
    assert run_trial(base, sweep, trial)["ticks_HOLD"] >= int(hidden.sum())


def test_with_six_points_left_the_servo_goes_on(small_sweep):
    """Two of 8 hidden: six left, as many as the estimate needs with its warm start."""
    sweep, bases = load_sweep(small_sweep)
    base = bases[""]
    trajectory = simulate(trial_scenario(base, sweep, Trial(0, "switching", lost_points=2)))
    hidden = (trajectory.time >= 5.0) & (trajectory.time < 8.0)
    assert not np.any(trajectory.state[hidden] == Mode.HOLD)
    assert np.all(np.linalg.norm(np.hstack((trajectory.omega, trajectory.v))[hidden], axis=1) > 0)


def test_an_interrupted_sweep_resumes_to_the_same_table(small_sweep, tmp_path):
    with ProcessPoolExecutor(2) as executor:
        reference = read_table(run_sweep(small_sweep, tmp_path / "whole", executor))
    assert len(reference) == 20 and list(reference[0]) == COLUMNS

    def interrupt_after_five(done, total):
        if done >= 5:
            raise KeyboardInterrupt

    out = tmp_path / "interrupted"
    with ProcessPoolExecutor(2) as executor, pytest.raises(KeyboardInterrupt):
        run_sweep(small_sweep, out, executor, progress=interrupt_after_five)
    partial = read_table(out / "results.csv")
    assert 5 <= len(partial) < 20
    with open(out / "results.csv", "a") as f:
        f.write("19,pbvs,0.0,0.0,0,12.3")  # a row torn by the interrupt
    with ProcessPoolExecutor(2) as executor:
        resumed = read_table(run_sweep(small_sweep, out, executor))
    assert _without_wall_time(resumed) == _without_wall_time(reference)


def test_a_dask_cluster_gives_the_same_table_as_local_processes(small_sweep, tmp_path):
    from distributed import Client, LocalCluster

    with ProcessPoolExecutor(2) as executor:
        local = read_table(run_sweep(small_sweep, tmp_path / "local", executor))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            dask = read_table(run_sweep(small_sweep, tmp_path / "dask", client.get_executor()))
    assert len(local) == 20
    assert _without_wall_time(dask) == _without_wall_time(local)


def test_the_sweep_command_writes_the_table_and_the_report(small_sweep, tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, str(ROOT / "diagrams" / "sweep.py"), str(small_sweep), "--out", str(out), "--trials", "3"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    assert len(read_table(out / "results.csv")) == 6  # 3 starts x 2 laws
    report = (out / "report.md").read_text()
    assert "| switching |" in report and "| pbvs |" in report
    assert (out / "figures" / "outcomes.png").exists()
    assert "100%" in result.stderr  # the progress bar


def test_a_policy_gets_its_row_in_a_run_in_which_no_frame_arrives_as_a_law_does(tmp_path):
    """A latency longer than the run: no frame ever arrives. The policy is never asked;
    its row holds throughout and is the ibvs law's, which the scripted policy computes."""
    path = tmp_path / "sweep.yaml"
    path.write_text(
        f"base: {DIAGRAMS / 'example1.yaml'}\ntrials: 1\nlaws: [ibvs, policy]\n"
        "policy: drake_vs.policy:ibvs_policy\nlatency: [1.0]\nduration: 0.5\n"
    )
    with ThreadPoolExecutor(1) as executor:
        ibvs, policy = sorted(read_table(run_sweep(path, tmp_path / "out", executor)), key=lambda row: row["law"])
    assert ibvs["ticks_HOLD"] == policy["ticks_HOLD"] == "10"  # 0.5 s of 50 ms ticks
    drop = lambda row: {k: v for k, v in row.items() if k not in ("law", "wall_time", "wall_time_per_tick")}  # noqa: E731
    assert drop(policy) == drop(ibvs)


def test_a_policy_or_law_file_changed_since_the_sweep_started_is_refused_naming_it(tmp_path):
    # A copy of the shipped law under a name of its own: a process refuses a second file
    # that defines a name another has taken, and the suite loads the shipped one too.
    law = tmp_path / "saturated_ibvs.py"
    law.write_text((DIAGRAMS / "saturated_ibvs.py").read_text().replace('Law("saturated_ibvs"', 'Law("copied_ibvs"'))
    base = (DIAGRAMS / "own_law.yaml").read_text().replace("law: saturated_ibvs", "law: copied_ibvs")
    (tmp_path / "own_law.yaml").write_text(base)
    policy = tmp_path / "still.py"
    policy.write_text("def p(obs):\n    return [0.0] * 6\n")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("base: own_law.yaml\ntrials: 1\nlaws: [copied_ibvs, policy]\npolicy: still.py:p\nduration: 1\n")
    out = tmp_path / "out"
    with ProcessPoolExecutor(2) as executor:
        table = run_sweep(sweep, out, executor)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    for file in (law, policy):
        text = file.read_text()
        file.write_text(text + "# edited\n")
        result = subprocess.run(
            [sys.executable, str(ROOT / "diagrams" / "sweep.py"), str(sweep), "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert f"{file} has changed since the sweep in {out} started" in result.stderr, result.stderr
        file.write_text(text)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    # A worker checks them too: one changed after the checks stops the sweep at its next trial.
    loaded, bases = load_sweep(sweep)
    files = {str(policy): "0" * 64}
    with pytest.raises(ScenarioError, match=f"{policy} has changed since the sweep started"):
        run_trial_of_text(yaml_dump_typed(bases[""]), loaded, Trial(0, "policy"), files)
    with ProcessPoolExecutor(2) as executor:  # both as they were: it resumes, nothing to run
        assert len(read_table(run_sweep(sweep, out, executor))) == len(read_table(table)) == 2


def test_a_trial_whose_row_the_table_would_refuse_stops_the_sweep_and_the_rest_resumes(tmp_path, monkeypatch):
    # A twist of 1e300 can leave a figure of the run beyond any float: such a row is not
    # appended (the table would refuse it at every resume), the sweep stops in one line.
    from drake_vs import sweep as sweep_module

    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {DIAGRAMS / 'example2.yaml'}\ntrials: 3\nseed: 3\nlaws: [pbvs]\nduration: 2\n")
    real = sweep_module.run_trial

    def beyond_any_float(base, sweep, trial):
        row = real(base, sweep, trial)
        return row | {"final_position_error": math.inf} if trial.index == 1 else row

    monkeypatch.setattr(sweep_module, "run_trial", beyond_any_float)
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as executor, pytest.raises(ScenarioError) as error:
        run_sweep(path, out, executor)
    assert str(error.value) == (
        "trial 1 (pbvs): its row cannot be recorded: final_position_error is inf, not a finite number"
    )
    assert [row["trial"] for row in read_table(out / "results.csv")] == ["0"]
    monkeypatch.undo()
    with ThreadPoolExecutor(1) as executor:
        assert [row["trial"] for row in read_table(run_sweep(path, out, executor))] == ["0", "1", "2"]


ARM_BASE = f"base: {DIAGRAMS / 'arm7_example2.yaml'}\n"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("trials: 0\n", "trials must be in"),
        ("lawz: [pbvs]\n", "unknown"),
        ("base: nope.yaml\n", "cannot read"),
        (ARM_BASE + f"robots: [{DIAGRAMS / 'example2.yaml'}]\n", "has no robot section"),
        (ARM_BASE + "robots: []\n", "robots needs at least one"),
        (ARM_BASE + "robots: [nope.yaml]\n", "cannot read"),
        (f"base: {DIAGRAMS / 'example2.yaml'}\nhand_eye_error: [0.0, 1.0]\n", "hand_eye_error needs an arm"),
        (ARM_BASE + "hand_eye_error: [45.0]\n", "a calibrated mount is off by at most"),
        (ARM_BASE + "hand_eye_error: [-1.0]\n", "non-negative"),
        (ARM_BASE + "hand_eye_error: [1.0]\nhand_eye_translation_per_deg: 1.0\n", "a calibrated mount"),
    ],
)
def test_bad_sweeps_are_one_line_and_exit_2(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = subprocess.run(
        [sys.executable, str(ROOT / "diagrams" / "sweep.py"), str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and expected in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_table_with_other_columns_is_refused_and_left_untouched(small_sweep, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    old = "trial,law,fov_kept,converged\n0,switching,True,True\n"  # a table of another version
    (out / "results.csv").write_text(old)
    result = subprocess.run(
        [sys.executable, str(ROOT / "diagrams" / "sweep.py"), str(small_sweep), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "other columns" in result.stderr
    assert (out / "results.csv").read_text() == old


@pytest.mark.parametrize(
    "earlier",
    EARLIER_COLUMNS,
    ids=[
        "before how a run ended and the guard",
        "before the benchmark's figures",
        "before the arm's previewed room",
        "before the arm's columns",
        "before the camera's chain",
        "before the CBF modes",
    ],
)
def test_a_table_of_earlier_columns_is_resumed_and_migrated(small_sweep, tmp_path, earlier):
    # The table of a sweep stopped halfway by an earlier version, without the arm's
    # columns (and the camera chain's, and ticks_FILTERED and ticks_FALLBACK): its rows are
    # kept (as 0, or empty, in those columns) and the rest is run.
    with ProcessPoolExecutor(2) as executor:
        reference = read_table(run_sweep(small_sweep, tmp_path / "whole", executor))
    out = tmp_path / "earlier"
    out.mkdir()
    (out / "resolved_sweep.yaml").write_bytes((tmp_path / "whole" / "resolved_sweep.yaml").read_bytes())
    rows = [{name: row[name] for name in earlier} for row in reference[:7]]
    with open(out / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=earlier)
        writer.writeheader()
        writer.writerows(rows)
    assert [row["ticks_FILTERED"] for row in read_table(out / "results.csv")] == ["0"] * 7
    with ProcessPoolExecutor(2) as executor:
        resumed = read_table(run_sweep(small_sweep, out, executor))
    assert (out / "results.csv").read_text().splitlines()[0].split(",") == COLUMNS
    kept = [{name: row[name] for name in earlier if name != "wall_time"} for row in resumed[:7]]
    assert kept == [{name: row[name] for name in earlier if name != "wall_time"} for row in reference[:7]]
    if "guard_ticks" not in earlier:
        assert all(row["end_mode"] == row["guard_ticks"] == "" for row in resumed[:7])  # not measured
    if "image_path_px" not in earlier:
        assert all(row["image_path_px"] == row["time_to_5_percent"] == "" for row in resumed[:7])  # not measured
    if "max_frame_age" not in earlier:
        assert all(row["max_frame_age"] == "" for row in resumed[:7])  # not measured by the earlier version
    assert all(row["robot"] == row["robot_status"] == "" for row in resumed[:7])  # the base's free-flying camera
    assert _without_wall_time(resumed[7:]) == _without_wall_time(reference[7:])
    assert [row["wall_time"] for row in resumed[:7]] == [row["wall_time"] for row in reference[:7]]  # kept, not rerun


def _row(trial, law, converged, fov_kept, time, wall_time, filtered=0):
    """A row as read back from a table, of a trial of 100 ticks."""
    row = dict.fromkeys(COLUMNS, "0")
    row |= {"trial": str(trial), "law": law, "intrinsics_error": "0.0", "pixel_noise": "0.0"}
    row |= {"converged": str(converged), "fov_kept": str(fov_kept), "time_to_converge": str(time) if converged else ""}
    row |= {"path_ratio": "1.0", "final_position_error": "0.001", "final_rotation_error": "0.001"}
    row |= {"ticks_S1": str(100 - filtered), "ticks_FILTERED": str(filtered), "wall_time": str(wall_time)}
    row |= {"end_mode": "CONVERGED" if converged else "S1", "least_guard_factor": "1.0"}
    return row


def test_the_report_puts_every_law_in_one_table_and_says_where_each_wins():
    rows = [_row(k, "switching", True, True, 100.0 + k, 0.01) for k in range(4)]
    rows += [_row(k, "cbf", k < 3, True, 80.0 + k, 0.02, filtered=10 + k) for k in range(4)]
    lines = {line.split(" | ")[3]: line for line in markdown_table(rows).splitlines()[2:]}
    assert list(lines) == ["switching", "cbf"]  # in the order of LAWS
    # success, FOV kept, t50; the CBF column; the wall time per tick (10 ms / 100 ticks = 100 us)
    assert "| 100.0 % | 100.0 % | 101.5 |" in lines["switching"] and "| – | 0 % | 100 |" in lines["switching"]
    assert "| 75.0 % | 100.0 % | 81.0 |" in lines["cbf"] and "| 12 | 0 % | 200 |" in lines["cbf"]
    wins = leaders(rows)
    assert "success: switching (100.0 %)" in wins and "FOV kept: switching, cbf (100.0 %)" in wins
    assert "median time to converge: cbf (81.0 s)" in wins and "µs" not in wins


def test_a_torn_row_of_an_earlier_table_is_dropped(tmp_path):
    earlier = EARLIER_COLUMNS[-1]
    row = {name: value for name, value in _row(0, "switching", True, True, 100.0, 0.01).items() if name in earlier}
    table = tmp_path / "results.csv"
    with open(table, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=earlier)
        writer.writeheader()
        writer.writerow(row)
    line = table.read_text().splitlines()[1]
    table.write_text(table.read_text() + line.replace("0,", "1,", 1)[: len(line) - 12])  # a second row, cut short
    rows = read_table(table)
    assert len(rows) == 1 and rows[0]["ticks_FALLBACK"] == "0"


def test_an_arm_sweep_runs_each_start_on_each_robot_and_hand_eye_error(tmp_path):
    """Two starts on arm7 and the UR-like arm, each calibrated and off by 3 deg, 15 mm: a row
    each with the robot's name and status, the starts reachable with room and in view of
    the true camera, one error direction per start at every size, and the report's arm
    section."""
    from drake_vs.sweep import _hand_eye, trials

    sweep_file = tmp_path / "arm.yaml"
    text = (DIAGRAMS / "sweep_arm.yaml").read_text().replace("trials: 200", "trials: 2")
    text = text.replace("base: arm7_example2.yaml", ARM_BASE.strip()).replace(
        "hand_eye_error: [0.0, 1.0, 3.0]", "hand_eye_error: [0.0, 3.0]"
    )
    text = text.replace(
        "robots: [arm7_example2.yaml, ur_example2.yaml]",
        f"robots: [{DIAGRAMS / 'arm7_example2.yaml'}, {DIAGRAMS / 'ur_example2.yaml'}]",
    )
    sweep_file.write_text(text)
    sweep, bases = load_sweep(sweep_file)
    assert len(trials(sweep)) == 8
    for trial in trials(sweep):
        scenario = trial_scenario(bases[trial.robot], sweep, trial)
        error = scenario.robot.hand_eye_error
        if trial.hand_eye_error == 0:
            assert error is None
            continue
        assert np.linalg.norm(error.rotation) == pytest.approx(np.radians(3.0))
        assert np.linalg.norm(error.translation) == pytest.approx(0.015)
        unit = _hand_eye(sweep, trial.index, 1.0)  # the same axis and direction at every size
        np.testing.assert_allclose(error.rotation, 3.0 * np.asarray(unit.rotation))
    with ProcessPoolExecutor(2) as executor:
        rows = read_table(run_sweep(sweep_file, tmp_path / "out", executor))
    assert len(rows) == 8
    assert {row["robot"] for row in rows} == {str(DIAGRAMS / "arm7_example2.yaml"), str(DIAGRAMS / "ur_example2.yaml")}
    assert all(row["robot_status"] in ("ok", "stuck", "no_solution", "departed", "singular") for row in rows)
    assert all(float(row["peak_joint_speed"]) > 0 for row in rows)
    assert all(float(row["path_room"]) >= 0 for row in rows)  # measured on every arm trial
    assert all(row["fov_kept"] == "True" for row in rows)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## The arms" in report and "### Failures" in report and "success, followable" in report
