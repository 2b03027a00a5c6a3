"""The benchmark: its tasks start where they claim, its figures are what they say, the
Gymnasium environment runs a policy as the servo runs a law, and its tables do not
depend on where they were run."""

import csv
import dataclasses
import math
import re
import signal
import subprocess
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT

from drake_vs.benchmark import load_benchmark, parts, run_benchmark, task_start
from drake_vs.core.camera import project
from drake_vs.diagram import simulate
from drake_vs.results.benchmark_report import README_BEGIN, README_END, readme_table
from drake_vs.results.summary import summarize, time_to_fraction
from drake_vs.results.table import read_table
from drake_vs.scenario.checks import load_scenario
from drake_vs.scenario.quantities import image_bands, initial_pose, target_points, true_intrinsics
from drake_vs.sweep import load_sweep, with_base_values

BENCHMARK = DIAGRAMS / "benchmark.yaml"


def _tasks():
    return {task.name: task for task in load_benchmark(BENCHMARK).tasks}


def test_each_task_starts_where_it_claims():
    tasks = _tasks()
    base = load_scenario(DIAGRAMS / "example2.yaml")
    centroid = target_points(base).mean(axis=0)
    distance = np.linalg.norm(centroid)  # of the goal camera to the target's centroid
    for name, angle in (("optical_axis_30", 30), ("optical_axis_90", 90), ("optical_axis_160", 160)):
        X = task_start(tasks[name], base)
        turned = X.rotation().ToAngleAxis()
        assert math.degrees(turned.angle()) == pytest.approx(angle, abs=1e-9)
        assert turned.axis() == pytest.approx([0, 0, 1], abs=1e-12)
        assert X.translation() == pytest.approx(np.zeros(3), abs=1e-15)
    X = task_start(tasks["optical_axis_180"], base)  # 180 deg: the image turned upside down
    assert X.rotation().matrix() == pytest.approx(np.diag([-1.0, -1.0, 1.0]), abs=1e-12)
    for name, axis in (("orbit_y_60", [0, 1, 0]), ("orbit_x_60", [1, 0, 0]), ("orbit_y_90", [0, 1, 0])):
        X = task_start(tasks[name], base)
        turned = X.rotation().ToAngleAxis()
        assert math.degrees(turned.angle()) == pytest.approx(tasks[name].rotation_deg, abs=1e-9)
        assert turned.axis() == pytest.approx(axis, abs=1e-12)  # parallel to the image plane
        # an orbit: as far from the target's centroid as the goal, which it sees where the goal does
        assert np.linalg.norm(X.translation() - centroid) == pytest.approx(distance, rel=1e-12)
        assert X.inverse() @ centroid == pytest.approx(centroid, abs=1e-12)
    for name, factor in (("approach", 2.0), ("retreat", 0.7)):  # along the optical axis
        X = task_start(tasks[name], base)
        assert X.rotation().matrix() == pytest.approx(np.eye(3))
        assert X.translation()[:2] == pytest.approx([0, 0], abs=1e-15)
        assert X.inverse() @ np.array([0, 0, distance]) == pytest.approx([0, 0, factor * distance], abs=1e-12)
    lateral = task_start(tasks["lateral"], base).translation()
    assert lateral == pytest.approx([0.25 * distance, 0, 0])
    assert task_start(tasks["example2"], base).IsExactlyEqualTo(initial_pose(base))


def test_every_start_of_the_shipped_benchmark_keeps_the_points_in_view():
    # What the sweep checks of a fixed start, on every part of the shipped benchmark.
    for part in parts(load_benchmark(BENCHMARK), DIAGRAMS):
        if part.tasks is None or part.sweep.base.endswith("arm7_example2.yaml"):
            continue  # random starts are drawn in view; the arm's are checked with its reach below
        base = load_scenario(part.sweep.base)
        for k in range(part.sweep.trials):
            start = part.sweep.starts[k]
            X = task_start(part.tasks[k], base)
            assert X.translation() == pytest.approx(start.position, abs=1e-12)
            pixels, depths = project(target_points(base), X, true_intrinsics(base))
            assert np.all(depths > 0) and np.all(image_bands(base).distances(pixels) >= 0), part.tasks[k].name


def test_time_to_a_fraction_of_the_first_error():
    time = np.array([0.0, 0.05, 0.10, 0.15, 0.20])
    assert time_to_fraction(time, np.array([10.0, 6.0, 0.5, 0.4, 0.6]), 0.05) == 0.10  # 0.5 = 5 % of 10
    assert time_to_fraction(time, np.array([10.0, 6.0, 0.6, 0.7, 0.6]), 0.05) is None
    assert time_to_fraction(time[:0], np.array([]), 0.05) is None


def test_the_figures_of_a_rotation_about_the_optical_axis_against_its_closed_form():
    # A rotation about the optical axis only: the switching law turns the camera about it
    # at omega = -lambda_r theta, with no translation. Each point's image then is K R_z(-theta) m*:
    # its path and the pixel error follow from the camera's angle theta alone.
    base = load_scenario(DIAGRAMS / "example2.yaml")
    start = task_start(_tasks()["optical_axis_30"], base)
    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    angle_axis = start.rotation().ToAngleAxis()
    scenario.initial_camera.rotation = (angle_axis.angle() * angle_axis.axis()).tolist()
    scenario.initial_camera.position = [0.0, 0.0, 0.0]
    scenario.simulation.duration = 40.0
    tr = simulate(scenario)
    s = summarize(tr, scenario)
    theta = np.array([np.arctan2(R[1, 0], R[0, 0]) for R in tr.camera_rotation])
    m_desired = target_points(base)[:, :2] / target_points(base)[:, 2:]
    K = true_intrinsics(base)

    def pixels(angle):
        c, s_ = np.cos(-angle), np.sin(-angle)
        m = m_desired @ np.array([[c, s_], [-s_, c]])  # rows: R_z(-angle) m*
        return m * K[[0, 1], [0, 1]] + K[:2, 2]

    images = np.array([pixels(a) for a in theta])
    path = np.linalg.norm(np.diff(images, axis=0), axis=2).sum(axis=0).mean()
    error = np.linalg.norm(images - pixels(0.0), axis=2).mean(axis=1)
    first = np.flatnonzero(error <= 0.05 * error[0])[0]
    assert s["image_path_px"] == pytest.approx(path, rel=1e-9)
    assert s["time_to_5_percent"] == pytest.approx(tr.time[first])
    assert s["peak_rotation_speed"] == pytest.approx(0.1 * math.radians(30), rel=1e-9)  # lambda_r theta_0
    assert s["peak_translation_speed"] == 0.0
    assert 25.0 < s["time_to_5_percent"] < 35.0  # ln(20) / lambda_r = 30 s
    assert s["wall_time_per_tick"] == pytest.approx(tr.wall_time / len(tr.time))


TINY = f"""
laws: [ibvs]
duration: 120
tasks:
  - {{name: optical_axis_90, family: rotation about the optical axis, base: {DIAGRAMS / "example2.yaml"},
      rotation_deg: 90}}
  - {{name: example2, family: the paper's examples, base: {DIAGRAMS / "example2.yaml"}, from_base: true}}
random: {{base: {DIAGRAMS / "example2.yaml"}, starts: 2}}
variants:
  - {{name: noise, pixel_noise: 0.5}}
quick: {{tasks: [optical_axis_90], random_starts: 1}}
"""


def _figures(rows):
    """The rows without what depends on the machine (wall time) and on the law's name."""
    return [{k: v for k, v in r.items() if k not in ("law", "wall_time_per_tick", "wall_time")} for r in rows]


def test_a_scripted_ibvs_policy_through_the_environment_scores_as_the_ibvs_law(tmp_path):
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY)
    with ProcessPoolExecutor(2) as executor:
        rows = run_benchmark(bench, tmp_path / "out", executor, policy="drake_vs.policy:ibvs_policy")
    ibvs = [r for r in rows if r["law"] == "ibvs"]
    policy = [r for r in rows if r["law"] == "policy"]
    assert len(ibvs) == len(policy) == 2 + 2 + 2  # two tasks, nominal and with noise; two random starts
    assert _figures(policy) == _figures(ibvs)
    assert {r["fov_kept"] for r in ibvs} == {"True", "False"}  # IBVS loses a point in Example 2: both outcomes


def test_the_environment_follows_the_gymnasium_api_and_ends_its_episodes():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    from drake_vs.gym import ServoEnv
    from drake_vs.policy import ibvs_policy

    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    scenario.simulation.duration = 3.0
    env = ServoEnv(scenario)
    with warnings.catch_warnings():  # its recommendations: unbounded observations, a twist not normalised
        warnings.simplefilter("ignore", UserWarning)
        check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and not info["ended"]
    steps, done, truncated = 0, False, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(ibvs_policy(obs))
        assert reward <= 0.0
        done, steps = terminated or truncated, steps + 1
    assert truncated and steps == 60  # 3 s of 50 ms ticks, each with a fresh frame: an action each
    # the scripted IBVS policy, stepped by the environment, moves the camera as the ibvs law does
    law = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, law="ibvs"))
    reference = simulate(law, until_settled=True)
    assert np.array_equal(env.run.trajectory.camera_position, reference.camera_position)
    assert np.array_equal(env.run.trajectory.omega, reference.omega)
    with pytest.raises(RuntimeError):
        env.step(np.zeros(6))
    env.reset()
    env.step(np.zeros(6))
    env.reset()  # mid-episode: its simulation is ended first
    with pytest.raises(ValueError):
        env.step(np.array([np.nan] * 6))
    env.close()
    made = gymnasium.make("drake_vs/Servo-v0")
    obs, _ = made.reset(seed=1, options={"task": "optical_axis_90"})
    assert obs["pixels"].shape == (8, 2)
    made.close()


def test_local_and_dask_runs_give_the_same_tables(tmp_path):
    from distributed import Client, LocalCluster

    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY.replace("laws: [ibvs]", "laws: [switching, ibvs]"))
    with ProcessPoolExecutor(1) as executor:
        local = run_benchmark(bench, tmp_path / "local", executor, quick=True)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            dask = run_benchmark(bench, tmp_path / "dask", client.get_executor(), quick=True)
    assert _figures(dask) == _figures(local) and len(local) == 4

    def tables(out):
        text = (out / "BENCHMARK.md").read_text().replace(str(out), "OUT")
        return text.split("## Time per control tick")[0]  # the machine's own figures after it

    assert tables(tmp_path / "dask") == tables(tmp_path / "local")
    before = (tmp_path / "local" / "benchmark.csv").read_bytes()
    with ProcessPoolExecutor(1) as executor:  # done already: nothing is run again
        run_benchmark(bench, tmp_path / "local", executor, quick=True)
    assert (tmp_path / "local" / "benchmark.csv").read_bytes() == before


def test_the_readme_results_table_is_a_fresh_quick_run(tmp_path):
    # The README's table is what drake-vs-benchmark --quick makes of the shipped benchmark.
    readme = (ROOT / "README.md").read_text()
    block = readme.split(README_BEGIN)[1].split(README_END)[0].strip()
    with ProcessPoolExecutor(2) as executor:
        rows = run_benchmark(BENCHMARK, tmp_path / "quick", executor, quick=True)
    assert block == readme_table(rows)


def _benchmark(*args):
    return subprocess.run(
        [sys.executable, "-m", "drake_vs.benchmark_cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    "text, expected",
    [
        ("lawz: [ibvs]\n", "unknown"),
        ("tasks:\n  - {name: a, family: f, base: B}\n  - {name: a, family: f, base: B}\n", "listed twice"),
        ("tasks:\n  - {name: a b, family: f, base: B}\n", "not a name"),
        ("tasks:\n  - {name: a, family: f, base: B, about: moon}\n", "about must be one of"),
        ("tasks:\n  - {name: a, family: f, base: B, axis: [0, 0, 0]}\n", "axis (non-zero)"),
        ("quick: {tasks: [nope]}\n", "quick lists the task nope"),
        ("random: {base: B, starts: -1}\n", "random.starts"),
        ("laws: [nolaw]\ntasks:\n  - {name: a, family: f, base: B, rotation_deg: 30}\n", "nolaw"),
        ("tasks:\n  - {name: a, family: f, base: B, translation: [0, 0, 0.9]}\n", "is behind the camera"),
        ("tasks:\n  - {name: a, family: f, base: B, rotation_deg: 1e400}\n", "finite"),
        ("variants:\n  - {name: nominal}\n", "not nominal"),
        ("tasks:\n  - {name: a, family: f, base: nope.yaml}\n", "cannot read"),
    ],
)
def test_bad_benchmarks_are_one_line_and_exit_2(tmp_path, text, expected):
    # B: Example 2's scene; a benchmark without random starts of its own gets one of it
    path = tmp_path / "bad.yaml"
    text = text if "random" in text else text + "random: {base: B, starts: 1}\n"
    path.write_text(text.replace("base: B", f"base: {DIAGRAMS / 'example2.yaml'}"))
    result = _benchmark(path, "--out", tmp_path / "out")
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and expected in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "policy, expected",
    [
        ("nocolon", "not module:callable"),
        ("no_such_module_anywhere:act", "ModuleNotFoundError"),
        ("drake_vs.policy:not_there", "has no callable not_there"),
        ("missing.py:act", "is not a file"),
    ],
)
def test_a_bad_policy_is_one_line_and_exit_2(tmp_path, policy, expected):
    result = _benchmark("--quick", "--out", tmp_path / "out", "--policy", policy)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and expected in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


def test_a_policy_that_fails_or_answers_nonsense_stops_the_benchmark_in_one_line(tmp_path):
    (tmp_path / "bad_policy.py").write_text(
        "import numpy as np\ndef nan(obs):\n    return np.full(6, np.nan)\ndef fails(obs):\n    raise KeyError('x')\n"
    )
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY)
    for name, expected in (("nan", "finite twist"), ("fails", "the policy failed: KeyError")):
        result = _benchmark(bench, "--quick", "--out", tmp_path / name, "--policy", f"{tmp_path}/bad_policy.py:{name}")
        assert result.returncode == 2
        last = result.stderr.strip().split("\n")[-1]  # after the progress bar, erased by its \r
        assert last.startswith("drake-vs-benchmark: error: its sweep example2-nominal: trial 0 (policy)"), last
        assert expected in last, result.stderr


def test_quick_on_a_benchmark_whose_quick_section_selects_no_run_is_one_line(tmp_path):
    bench = tmp_path / "tasks_only.yaml"
    bench.write_text(TINY.split("random:")[0] + "random: {starts: 0}\n")  # no quick section: no task of it
    result = _benchmark(bench, "--quick", "--out", tmp_path / "out")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "--quick selects no run" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


def test_a_folder_that_is_not_a_benchmark_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    result = _benchmark("--quick", "--out", out)
    assert result.returncode == 2 and "not a benchmark's" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_the_csv_names_each_run_by_task_and_variant(tmp_path):
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY)
    with ProcessPoolExecutor(2) as executor:
        run_benchmark(bench, tmp_path / "out", executor)
    with open(tmp_path / "out" / "benchmark.csv") as f:
        rows = list(csv.DictReader(f))
    named = {(r["task"], r["variant"]) for r in rows}
    assert named == {
        ("optical_axis_90", "nominal"),
        ("example2", "nominal"),
        ("optical_axis_90", "noise"),
        ("example2", "noise"),
        ("start_0", "nominal"),
        ("start_1", "nominal"),
    }
    text = (tmp_path / "out" / "BENCHMARK.md").read_text()
    assert re.search(r"\| optical_axis_90 \| noise \| [0-9.]+ s \(\d+ px\) \|", text)
    assert "## General motion: 2 random starts" in text
    base = load_scenario(DIAGRAMS / "example2.yaml")
    noisy = with_base_values(load_sweep(tmp_path / "out" / "sweeps" / "example2-noise.yaml")[0], base)
    assert noisy.pixel_noise == [0.5]


def test_the_observation_can_hold_the_rendered_frame_its_pixels_were_found_in():
    from drake_vs.gym import ServoEnv

    scenario = load_scenario(DIAGRAMS / "example2_rendered.yaml")
    scenario.simulation.duration = 0.5
    env = ServoEnv(scenario, image=True)
    obs, _ = env.reset()
    assert env.observation_space.contains(obs) and obs["image"].shape == (200, 320, 3)
    background = obs["image"][0, 0].astype(int)
    for u, v in obs["pixels"]:  # each marker found where the frame shows it, off the background
        patch = obs["image"][int(v) - 1 : int(v) + 2, int(u) - 1 : int(u) + 2].astype(int)
        assert np.abs(patch - background).sum(axis=2).max() > 60
    env.close()
    with pytest.raises(ValueError, match="rendered camera"):
        ServoEnv(load_scenario(DIAGRAMS / "example2.yaml"), image=True)


def test_a_benchmark_stopped_by_ctrl_c_resumes_to_the_same_table(tmp_path):
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY.replace("starts: 2", "starts: 12"))
    with ProcessPoolExecutor(2) as executor:
        whole = run_benchmark(bench, tmp_path / "whole", executor)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "drake_vs.benchmark_cli", str(bench), "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    done = lambda: sum(1 for table in out.glob("sweeps/*/results.csv") for _ in read_table(table))  # noqa: E731
    while done() < 3:
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert stderr.strip().split("\n")[-1] == f"drake-vs-benchmark: interrupted; finished runs are in {out / 'sweeps'}"
    assert not (out / "benchmark.csv").exists()  # written once every run is done
    with ProcessPoolExecutor(2) as executor:
        resumed = run_benchmark(bench, out, executor)
    assert _figures(resumed) == _figures(whole)


@pytest.mark.parametrize(
    "module, expected",
    [
        ("import sys\nsys.exit(0)\ndef p(obs):\n    return [0] * 6\n", "SystemExit"),
        ("raise KeyboardInterrupt\ndef p(obs):\n    return [0] * 6\n", "KeyboardInterrupt"),
    ],
    ids=["exit at import", "KeyboardInterrupt at import"],
)
def test_a_policy_module_that_exits_or_interrupts_is_one_line_and_exit_2(tmp_path, module, expected):
    (tmp_path / "p.py").write_text(module)
    result = _benchmark("--quick", "--out", tmp_path / "out", "--policy", f"{tmp_path}/p.py:p")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and expected in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


def test_a_policy_that_exits_mid_run_stops_the_benchmark_in_one_line(tmp_path):
    (tmp_path / "p.py").write_text("import sys\ndef p(obs):\n    sys.exit(3)\n")
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY)
    result = _benchmark(bench, "--quick", "--out", tmp_path / "out", "--policy", f"{tmp_path}/p.py:p")
    assert result.returncode == 2, result.stderr
    last = result.stderr.strip().split("\n")[-1]
    assert "its sweep example2-nominal: trial 0 (policy): the policy failed: SystemExit" in last, result.stderr


def test_a_policy_that_leaves_a_thread_running_does_not_keep_the_benchmark_from_ending(tmp_path):
    (tmp_path / "p.py").write_text(
        "import threading, time\n"
        "def p(obs):\n"
        "    threading.Thread(target=time.sleep, args=(1e9,)).start()  # not a daemon: it keeps its process\n"
        "    return [0.0] * 6\n"
    )
    bench = tmp_path / "tiny.yaml"
    bench.write_text(TINY)
    start = time.monotonic()
    result = _benchmark(bench, "--quick", "--out", tmp_path / "out", "--policy", f"{tmp_path}/p.py:p")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "BENCHMARK.md").is_file() and time.monotonic() - start < 200


@pytest.mark.parametrize(
    "action, expected",
    [(None, "got None"), (np.zeros((2, 3)), "of shape (2, 3)"), (np.zeros(6, complex), "complex128")],
    ids=["None", "2 x 3", "complex"],
)
def test_an_action_must_be_six_real_numbers(action, expected):
    from drake_vs.policy import checked_twist

    with pytest.raises(ValueError, match=re.escape(expected)):
        checked_twist(action)
    assert checked_twist([0, 0, 0.1, 0, 0, 1]).tolist() == [0, 0, 0.1, 0, 0, 1]


@pytest.mark.parametrize("name, text", [("BENCHMARK.md", "my notes\n"), ("sweeps/example2-nominal.yaml", "mine: 1\n")])
def test_a_users_file_where_a_benchmark_writes_is_never_replaced(tmp_path, name, text):
    out = tmp_path / "out"
    (out / "sweeps").mkdir(parents=True)
    (out / name).write_text(text)
    result = _benchmark("--quick", "--out", out)
    assert result.returncode == 2 and "use another --out" in result.stderr, result.stderr
    assert (out / name).read_text() == text and sorted(p.name for p in out.rglob("*")) == sorted(
        {"sweeps", *Path(name).parts}
    )


def test_laws_written_as_one_text_and_bad_laws_options_are_one_line(tmp_path):
    bench = tmp_path / "b.yaml"
    bench.write_text(TINY.replace("laws: [ibvs]", "laws: ibvs"))
    result = _benchmark(bench, "--out", tmp_path / "out")
    assert result.returncode == 2 and "laws is the text 'ibvs'; write a list, [ibvs]" in result.stderr, result.stderr
    for laws, expected in (("ibvs,", "an empty name"), ("ibvs,policy", "the one --policy scores")):
        result = _benchmark("--quick", "--out", tmp_path / "out", "--laws", laws)
        assert result.returncode == 2 and expected in result.stderr and len(result.stderr.splitlines()) == 1


def test_an_episode_in_which_no_frame_arrives_ends_at_reset_seeing_no_point():
    from drake_vs.core.switching import Mode
    from drake_vs.gym import ServoEnv

    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    scenario.camera.latency, scenario.simulation.duration = 1.0, 0.5  # no frame arrives in the run
    env = ServoEnv(scenario)
    obs, info = env.reset()
    assert info["ended"] and env.observation_space.contains(obs)
    assert not obs["visible"].any() and not obs["pixels"].any()
    assert np.all(env.run.trajectory.state == Mode.HOLD)  # throughout, as every law does
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(6))
    env.close()


def test_an_environment_dropped_without_close_ends_its_simulation():
    import gc
    import threading

    from drake_vs.gym import ServoEnv

    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    before = threading.active_count()
    for _ in range(5):
        env = ServoEnv(scenario)
        env.reset()
        del env
    gc.collect()
    deadline = time.monotonic() + 10
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert threading.active_count() == before


def test_the_action_space_is_the_budget_or_its_normalised_form():
    from gymnasium.utils.env_checker import check_env

    from drake_vs.core.law import MAX_SPEED
    from drake_vs.gym import ServoEnv

    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    scenario.simulation.duration = 1.0
    assert ServoEnv(scenario).action_space.high.tolist() == [MAX_SPEED] * 6
    scenario.controller.max_twist = [0.2, 0.1]
    env, normalized = ServoEnv(scenario), ServoEnv(scenario, normalized_actions=True)
    assert env.action_space.high.tolist() == [0.2] * 3 + [0.1] * 3 and env.action_space.bounded_below.all()
    assert normalized.action_space.low.tolist() == [-1.0] * 6 and normalized.action_space.high.tolist() == [1.0] * 6
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        check_env(normalized, skip_render_check=True)
    assert not [w for w in said if "action space" in str(w.message)], [str(w.message) for w in said]
    env.reset(seed=0)
    normalized.reset(seed=0)
    for action in ([1e300] * 6, [0, 0, 0.3, 0, 0, 0]):
        with pytest.raises(ValueError, match="an action must be"):
            env.step(np.array(action))
    with pytest.raises(ValueError, match=re.escape("within the action space, ±[1.0, 1.0")):
        normalized.step(np.array([0, 0, 1.5, 0, 0, 0]))
    # an action of 1 is the budget's bound: both move the camera alike
    assert np.array_equal(
        env.step(np.array([0, 0, 0.2, 0, 0, -0.1]))[0]["pixels"],
        normalized.step(np.array([0, 0, 1.0, 0, 0, -1.0]))[0]["pixels"],
    )
    env.close()
    normalized.close()
    assert ServoEnv().action_space.high.tolist() == [0.2] * 3 + [0.1] * 3  # the shipped benchmark's budget


@pytest.mark.parametrize(
    "options, expected",
    [
        ([("task", "optical_axis_90")], "must be a mapping, e.g. {'task': NAME}; got list"),
        ({"variant": "noise"}, "'variant' picks a variant of a task: give 'task' too"),
        ({"tsk": "optical_axis_90"}, "take 'task' and 'variant'; got 'tsk'"),
    ],
    ids=["list", "variant alone", "unknown"],
)
def test_reset_options_the_environment_does_not_take_are_refused(options, expected):
    from drake_vs.gym import ServoEnv

    env = ServoEnv(load_scenario(DIAGRAMS / "example1.yaml"))
    with pytest.raises(ValueError, match=re.escape(expected)):
        env.reset(options=options)


def test_an_environment_is_not_copied_and_its_deletion_never_fails():
    import copy

    from drake_vs.gym import ServoEnv

    env = ServoEnv(load_scenario(DIAGRAMS / "example1.yaml"))
    for _ in range(2):  # before an episode and during one
        with pytest.raises(TypeError, match="a ServoEnv cannot be copied"):
            copy.deepcopy(env)
        env.reset()
    env.close()
    ServoEnv.__new__(ServoEnv).__del__()  # one whose making failed: nothing to end, nothing raised


def test_what_a_benchmark_file_names_cannot_inject_markdown():
    from drake_vs.results.benchmark_report import benchmark_markdown

    row = {"task": "t", "variant": "nominal", "law": "ibvs", "converged": "True", "fov_kept": "True"}
    row |= {"robot_status": "ok", "time_to_converge": "1.0", "min_margin_px": "5"}
    rows = [row | {"family": "x\n## injected | <!-- *"}, row | {"task": "start_0", "family": "r\n## y"}]
    text = benchmark_markdown(rows, "drake-vs-benchmark b`\n## c.yaml")
    headings = [line for line in text.splitlines() if line.startswith("#")]
    assert headings[1:3] == ["## Speed", r"## X \#\# injected \| \<!-- \*"]
    assert r"## R \#\# y: 1 random starts" in headings
    assert "Made by `` drake-vs-benchmark b` ## c.yaml ``." in text
