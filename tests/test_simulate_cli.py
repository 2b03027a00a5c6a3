"""The simulate script end to end: outputs, and bad input (exit 2, one line, nothing written)."""

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT, stopped_run
from pydrake.common.yaml import yaml_dump_typed

from drake_vs.scenario import load_scenario

SCRIPT = ROOT / "diagrams" / "simulate.py"
SUMMARY_KEYS = {
    "converged",
    "peak_commanded_acceleration_rotation",
    "peak_commanded_jerk_translation",
    "stop_reason",
    "start_manipulability",
    "path_room",
    "time_to_converge",
    "fov_kept",
    "min_margin_px",
    "max_tick_shift_px",
    "ticks",
    "switches",
    "path_length",
    "straight_line_length",
    "max_distance_to_target",
    "final_position_error",
    "final_rotation_error",
    "wall_time",
    "realtime_factor",
}


def simulate(*args, timeout=300):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def test_default_run_is_example2_and_writes_every_output(tmp_path):
    out = tmp_path / "run"
    result = simulate("--out", out, "--duration", 20)
    assert result.returncode == 0, result.stderr
    assert "example2.yaml" in result.stdout and "law switching" in result.stdout
    data = np.load(out / "trajectory.npz")
    n_ticks = 400
    shapes = {
        "time": (n_ticks,),
        "camera_position": (n_ticks, 3),
        "camera_rotation": (n_ticks, 3, 3),
        "image_points": (n_ticks, 8, 2),
        "depth": (n_ticks, 8),
        "state": (n_ticks,),
        "omega": (n_ticks, 3),
        "v": (n_ticks, 3),
        "speed_factor": (n_ticks,),
        "speed_limit": (n_ticks,),
        "image_error": (n_ticks,),
        "estimate_status": (n_ticks,),
        "estimate_residual": (n_ticks,),
        "r_estimate": (n_ticks, 3),
        "t_dir_estimate": (n_ticks, 3),
        "parallax": (n_ticks,),
        "frame_exposure": (n_ticks,),
        "frame_fresh": (n_ticks,),
        "point_status": (n_ticks, 8),
        "frame_dropped": (n_ticks,),
        "wrong_matches": (n_ticks, 8),
        "carrier_status": (n_ticks,),
    }
    assert {k: data[k].shape for k in data.files} == shapes
    assert not data["carrier_status"].any()  # the free-flying camera always follows
    np.testing.assert_allclose(data["camera_position"][0], [-0.6, -0.1, 1.5])
    assert np.issubdtype(data["state"].dtype, np.integer)
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["ticks"]["S3"] > 0  # Example 2 backs off within 20 s
    for name in ("velocities", "camera_view", "path_3d", "states", "errors"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging left


def test_law_override_runs_the_pbvs_baseline(tmp_path):
    result = simulate(DIAGRAMS / "example1.yaml", "--law", "pbvs", "--duration", 5, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["law"] == "pbvs"


def test_runs_are_reproducible_with_noise(tmp_path):
    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    scenario.camera.pixel_noise = 0.5
    path = tmp_path / "noisy.yaml"
    path.write_text(yaml_dump_typed(scenario))
    for out in ("a", "b"):
        assert simulate(path, "--duration", 5, "--out", tmp_path / out).returncode == 0
    a, b = (np.load(tmp_path / out / "trajectory.npz") for out in ("a", "b"))
    np.testing.assert_array_equal(a["omega"], b["omega"])
    assert np.any(a["state"] >= 0)


def _example2():
    return load_scenario(DIAGRAMS / "example2.yaml")


def _with(change):
    scenario = copy.deepcopy(_example2())
    change(scenario)
    return yaml_dump_typed(scenario)


def _set(path, value):
    def change(scenario):
        *parents, last = path.split(".")
        obj = scenario
        for p in parents:
            obj = getattr(obj, p)
        setattr(obj, last, value)

    return change


CUBE = [[x, y, z] for x in (-0.15, 0.15) for y in (-0.15, 0.15) for z in (0.7, 1.0)]
PLANE = [
    [x, y, 0.8 + 0.1 * x]
    for x, y in [(-0.2, -0.1), (0.1, 0.2), (0.15, -0.15), (-0.1, 0.1), (0, 0), (0.2, 0.05), (-0.05, -0.2), (0.05, 0.12)]
]
EXAMPLE2_TEXT = (DIAGRAMS / "example2.yaml").read_text()
RENDERED_TEXT = (DIAGRAMS / "example2_rendered.yaml").read_text()


def _render_with(line: str) -> str:
    """example2_rendered.yaml with one more line in its camera.render section."""
    return RENDERED_TEXT.replace("    renderer_name: vtk", f"    renderer_name: vtk\n    {line}")


ARM_TEXT = (DIAGRAMS / "ur_example2.yaml").read_text()


def _arm_with(lines: str) -> str:
    """ur_example2.yaml with more lines in its robot section."""
    return ARM_TEXT.replace("  joint_damping: 400.0\n", "  joint_damping: 400.0\n" + lines)


BAD_SCENARIOS = {
    "negative max acceleration": (_with(_set("controller.max_acceleration", [-0.5, 0.25])), "max_acceleration"),
    "zero max acceleration": (_with(_set("controller.max_acceleration", [0.5, 0.0])), "max_acceleration"),
    "max acceleration of one number": (_with(_set("controller.max_acceleration", [0.5])), "max_acceleration"),
    "hand-eye translation of two entries": (
        _arm_with("  hand_eye_error: {translation: [0.001, 0.002]}\n"),
        "robot.hand_eye_error.translation must have 3 entries",
    ),
    "hand-eye rotation of four entries": (
        _arm_with("  hand_eye_error: {rotation: [0.01, 0, 0, 0]}\n"),
        "robot.hand_eye_error.rotation must have 3 entries",
    ),
    "hand-eye translation of a metre": (
        _arm_with("  hand_eye_error: {translation: [1.0, 0, 0]}\n"),
        "robot.hand_eye_error.translation is 1 m",
    ),
    "hand-eye rotation of 90 degrees": (
        _arm_with("  hand_eye_error: {rotation: [0, 1.5708, 0]}\n"),
        "robot.hand_eye_error.rotation",
    ),
    "hand-eye error of a huge number": (_arm_with("  hand_eye_error: {rotation: [1e300, 0, 0]}\n"), "1e+300"),
    "unknown key": (EXAMPLE2_TEXT.replace("  pixel_noise: 0.0", "  pixel_nosie: 0.0"), "unknown"),
    "wrong type": (EXAMPLE2_TEXT.replace("width: 320", "width: wide"), "width"),
    "float for an int": (EXAMPLE2_TEXT.replace("width: 320", "width: 320.5"), "width"),
    "an integer beyond Python's digits": (
        EXAMPLE2_TEXT.replace("  seed: 0", "  seed: " + "1" * 4400),
        "line 42: an integer of 4,400 digits; at most 4,300 are read",
    ),
    "not a mapping": ("- 1\n- 2\n", "dict"),
    "empty file": ("", "empty scenario file"),
    "fewer than 8 points": (_with(lambda s: s.target.points.pop()), "7 points"),
    "coplanar points": (_with(_set("target.points", PLANE)), "coplanar"),
    "symmetric cube": (_with(_set("target.points", CUBE)), "cube"),
    "point behind the camera": (
        _with(lambda s: s.target.points.append([-0.77, -0.15, 1.74])),
        "behind the initial camera",
    ),
    "point outside the image at start": (
        _with(lambda s: s.target.points.append([0.3, -0.35, 0.95])),
        "outside the image of the initial camera",
    ),
    "desired view outside A0": (_with(lambda s: s.target.points.append([0.38, 0.0, 0.8])), "A0"),
    "point behind the desired camera": (
        _with(lambda s: s.target.points.append([0.0, 0.0, -0.5])),
        "behind the desired camera",
    ),
    "singular K": (_with(_set("camera.K", [[320, 0, 160], [640, 0, 320], [0, 0, 1]])), "camera.K is singular"),
    "singular K_estimate": (_with(_set("camera.K_estimate", [[0, 0, 160], [0, 200, 100], [0, 0, 1]])), "K_estimate"),
    "K without last row 0 0 1": (_with(_set("camera.K", [[320, 0, 160], [0, 200, 100], [0, 1, 1]])), "last row"),
    "non-finite number": (
        EXAMPLE2_TEXT.replace("[-0.6, -0.1, 1.5]", "[-0.6, .nan, 1.5]"),
        "initial_camera.position[1]",
    ),
    "infinite gain": (EXAMPLE2_TEXT.replace("backward: 0.2", "backward: .inf"), "controller.gains.backward"),
    "zero period": (EXAMPLE2_TEXT.replace("period: 0.05 ", "period: 0.0 "), "controller.period"),
    "negative band": (EXAMPLE2_TEXT.replace("inner_band: 5 ", "inner_band: -5 "), "controller.inner_band"),
    "zero outer band": (EXAMPLE2_TEXT.replace("outer_band: 5 ", "outer_band: 0 "), "controller.outer_band"),
    "unknown law": (EXAMPLE2_TEXT.replace("law: switching", "law: magic"), "controller.law"),
    "negative assumed noise": (_with(_set("controller.pixel_noise", -0.5)), "controller.pixel_noise"),
    "negative hysteresis": (_with(_set("controller.hysteresis", -1.0)), "controller.hysteresis"),
    "negative dwell": (_with(_set("controller.dwell", -0.1)), "controller.dwell"),
    "negative retreat": (_with(_set("controller.max_retreat", -5.0)), "controller.max_retreat"),
    "negative terminal error": (_with(_set("controller.terminal_error", -0.02)), "controller.terminal_error"),
    "negative settle time": (_with(_set("controller.settle_time", -1.0)), "controller.settle_time"),
    "infinite dwell": (_with(_set("controller.dwell", float("inf"))), "controller.dwell"),
    "unknown measurement": (_with(_set("camera.measurement", "psychic")), "camera.measurement"),
    "rendered with pixel noise": (
        RENDERED_TEXT.replace("  measurement: rendered", "  measurement: rendered\n  pixel_noise: 0.5"),
        "for the analytic camera",
    ),
    "rendered with its own image size": (
        _render_with("width: 640"),
        "camera.render.width",
    ),
    "rendered with another renderer": (
        _render_with("renderer_class: RenderEngineGl"),
        "renderer_class",
    ),
    "zero marker radius": (
        RENDERED_TEXT.replace("  marker_radius: 0.01 ", "  marker_radius: 0.0 "),
        "camera.marker_radius",
    ),
    "rendered with a bad clipping range": (
        RENDERED_TEXT.replace("    clipping_near: 0.01 ", "    clipping_near: -1.0 "),
        "camera.render: the clipping range",
    ),
    "rendered with a camera pose of its own": (
        _render_with("X_BC: {translation: [0.05, 0, 0]}"),
        "camera.render.X_BC",
    ),
    "rendered with too many points": (
        _with(
            lambda s: (
                setattr(s.camera, "measurement", "rendered"),
                s.target.points.extend([[0.01 * k, 0.005 * k, 0.8] for k in range(30)]),
            )
        ),
        "at most 32",
    ),
    "rendered with a huge image": (
        RENDERED_TEXT.replace("  width: 320  ", "  width: 100000  "),
        "at most 4096",
    ),
    "rendered with a skewed K": (
        RENDERED_TEXT.replace("K: [[320, 0, 160]", "K: [[320, 3, 160]"),
        "skew",
    ),
}


@pytest.fixture
def previous_results(tmp_path):
    """An output folder holding an earlier run's summary, which bad input must not touch."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"earlier": true}\n')
    return out


def _assert_rejected(result, out, expected):
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert expected.lower() in lines[0].lower(), lines[0]
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert (out / "summary.json").read_text() == '{"earlier": true}\n'


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_is_one_line_and_exit_2(case, tmp_path, previous_results):
    text, expected = BAD_SCENARIOS[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    _assert_rejected(simulate(path, "--out", previous_results), previous_results, expected)


def test_missing_and_unreadable_files(tmp_path, previous_results):
    _assert_rejected(simulate(tmp_path / "nope.yaml", "--out", previous_results), previous_results, "cannot read")
    _assert_rejected(simulate(tmp_path, "--out", previous_results), previous_results, "cannot read")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    _assert_rejected(simulate(binary, "--out", previous_results), previous_results, "cannot read")


@pytest.mark.parametrize("args, expected", [(["--duration", "-1"], "positive"), (["--law", "magic"], "got 'magic'")])
def test_bad_arguments_are_one_line_and_exit_2(args, expected, previous_results):
    _assert_rejected(simulate(*args, "--out", previous_results), previous_results, expected)


def test_gains_that_would_break_assumption_1_are_paced_by_the_guard(tmp_path):
    """A rotation gain five times the paper's would move a point 20 px a tick: the guard
    paces it to the band, the summary says how often and by how much, and no warning is
    due; without the guard, the end-of-run check says assumption 1 did not hold."""
    path = tmp_path / "fast.yaml"
    path.write_text(EXAMPLE2_TEXT.replace("rotation: 0.1, translation", "rotation: 0.5, translation"))
    result = simulate(path, "--duration", 2, "--out", tmp_path / "out")
    assert result.returncode == 0 and "warning" not in result.stderr, result.stderr
    assert "the guard of assumption 1" in result.stdout and "least factor 0.2" in result.stdout
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["assumption_1_held"] and summary["guard_ticks"] > 0 and summary["least_guard_factor"] < 0.3
    result = simulate(path, "--duration", 2, "--out", tmp_path / "off", "--set", "{controller: {guard: false}}")
    assert result.returncode == 0 and "warning: assumption 1 did not hold" in result.stderr


@pytest.mark.parametrize("after", [0.5, 4.0])  # while importing or compiling; while simulating
def test_interrupt_writes_nothing(tmp_path, after):
    out = tmp_path / "out"
    status, stderr = stopped_run(SCRIPT, "--duration", 5000, "--out", out, signum=signal.SIGINT, after=after)
    assert status == 130, stderr
    assert "Traceback" not in stderr
    assert not out.exists() or not any(out.iterdir())


def test_a_second_signal_ends_a_run_whose_law_blocks_at_once(tmp_path):
    blocked = tmp_path / "blocked"
    law = (DIAGRAMS / "saturated_ibvs.py").read_text()
    (tmp_path / "saturated_ibvs.py").write_text(
        "import time\nCALLS = []\n"
        + law.replace(
            "    seen = view.consistent\n",
            f"    CALLS.append(1)\n    if len(CALLS) > 5:\n        open({str(blocked)!r}, 'w').close()\n"
            "        time.sleep(1e9)\n    seen = view.consistent\n",
        )
    )
    (tmp_path / "own_law.yaml").write_text((DIAGRAMS / "own_law.yaml").read_text())
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, str(SCRIPT), str(tmp_path / "own_law.yaml"), "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not blocked.exists():
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)  # only requests the stop, which the blocked law never gives a chance
    time.sleep(1.0)
    assert process.poll() is None
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143, stderr
    assert stderr.strip().splitlines()[-1] == "drake-vs-simulate: terminated again; stopped at once, no results written"
    assert "Traceback" not in stderr
    assert not out.exists()


def test_unwritable_output_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = simulate("--duration", 1, "--out", blocker / "sub")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert math.isfinite(os.path.getsize(blocker))


def test_lasting_imports_freeze_what_they_make_and_leave_the_collector_on_even_if_an_import_fails():
    import gc

    from drake_vs.command_line import lasting_imports

    frozen = gc.get_freeze_count()
    try:
        with pytest.raises(ImportError), lasting_imports():
            assert not gc.isenabled()
            kept = [[] for _ in range(100)]  # stand-ins for an import's objects (lists, which gc tracks)
            import drake_vs.no_such_module  # noqa: F401
        assert gc.isenabled()
        assert gc.get_freeze_count() >= frozen + len(kept)
    finally:
        gc.unfreeze()


def test_list_names_each_shipped_file_of_its_kind_wrapped_to_the_terminal():
    from drake_vs.scenario.shipped import listing, shipped

    scenarios = {path.stem for path in DIAGRAMS.glob("*.yaml") if not path.stem.startswith(("sweep_", "benchmark"))}
    for command, kind, expected in (
        ("drake_vs.simulate_cli", "scenario", scenarios),
        ("drake_vs.compare_cli", "scenario", scenarios),
        ("drake_vs.sweep_cli", "sweep", {path.stem for path in DIAGRAMS.glob("sweep_*.yaml")}),
        ("drake_vs.benchmark_cli", "benchmark", {"benchmark"}),
    ):
        result = subprocess.run(
            [sys.executable, "-m", command, "--list"],
            capture_output=True,
            text=True,
            timeout=120,
            env=os.environ | {"COLUMNS": "72"},
        )
        assert result.returncode == 0, result.stderr
        lines = result.stdout.splitlines()
        assert {line.split()[0] for line in lines if not line.startswith(" ")} == expected, kind
        assert all(len(line) <= 72 for line in lines) and "…" not in result.stdout, result.stdout
        # every word of each summary, none cut
        assert " ".join(result.stdout.split()) == " ".join(f"{name} {what}" for name, what in shipped(kind)), kind
    example2 = next(line for line in lines_of("drake_vs.simulate_cli") if line.startswith("example2 "))
    assert "Example 2 of Chesi et al." in example2
    narrow = listing("scenario", width=50).splitlines()
    assert all(len(line) <= 50 or len(line.split()) == 1 for line in narrow)  # but a word longer than a line


def test_laws_are_comma_separated_in_compare_and_benchmark_and_space_separated_too(tmp_path):
    from drake_vs import benchmark_cli, compare_cli
    from drake_vs.core.laws import NAMES

    laws = ["--laws", "switching,cbf", "ibvs"]
    assert compare_cli.parse_args([*laws, "--out", str(tmp_path / "f.png")], NAMES).laws == ["switching", "cbf", "ibvs"]
    assert benchmark_cli.parse_args([*laws, "--out", str(tmp_path)]).laws == ["switching", "cbf", "ibvs"]


def test_law_takes_the_scenarios_own_law_and_a_mistyped_one_suggests_the_nearest(tmp_path):
    for law in ("saturated_ibvs", "cbf_saturated_ibvs"):
        result = simulate("own_law", "--law", law, "--duration", 0.2, "--out", tmp_path / law)
        assert result.returncode == 0 and f"law {law}:" in result.stdout, result.stderr
    for scenario, law, nearest in (("example2", "ibv", "ibvs"), ("own_law", "cbf_saturated_ibs", "cbf_saturated_ibvs")):
        result = simulate(scenario, "--law", law, "--out", tmp_path / "out")
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert f"got {law!r} (did you mean {nearest}?)" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["drake_vs.simulate_cli", "drake_vs.sweep_cli", "drake_vs.benchmark_cli"])
def test_list_into_a_reader_that_closes_early_ends_quietly(command):
    listing = [sys.executable, "-m", command, "--list"]
    process = subprocess.Popen(listing, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # as `| head -1` does, before the listing is written
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 0 and stderr == b"", stderr.decode()


def lines_of(command):
    return subprocess.run([sys.executable, "-m", command, "--list"], capture_output=True, text=True).stdout.splitlines()


@pytest.mark.parametrize(
    "command, name, nearest",
    [
        ("drake_vs.simulate_cli", "exampel2", "example2"),
        ("drake_vs.simulate_cli", "arm7_exmple2.yaml", "arm7_example2"),
        ("drake_vs.sweep_cli", "sweep_glbal", "sweep_global"),
        ("drake_vs.benchmark_cli", "benchmarc", "benchmark"),
    ],
)
def test_an_unknown_name_suggests_the_nearest_shipped_file(tmp_path, command, name, nearest):
    result = subprocess.run(
        [sys.executable, "-m", command, name, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and f"did you mean {nearest}?" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "command", ["drake_vs.simulate_cli", "drake_vs.compare_cli", "drake_vs.sweep_cli", "drake_vs.benchmark_cli"]
)
def test_a_name_too_long_for_a_path_is_one_line(tmp_path, command):
    out = tmp_path / ("out.png" if command == "drake_vs.compare_cli" else "out")
    result = subprocess.run(
        [sys.executable, "-m", command, "a" * 5000, "--out", str(out)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "name of 5,000 characters is too long" in result.stderr and not out.exists(), result.stderr


def test_the_help_texts_stand_alone():
    for command in ("drake_vs.simulate_cli", "drake_vs.sweep_cli", "drake_vs.benchmark_cli", "drake_vs.compare_cli"):
        result = subprocess.run([sys.executable, "-m", command, "--help"], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0 and "README" not in result.stdout, result.stdout


def test_set_layers_keys_over_the_file_and_a_bad_one_is_one_line(tmp_path):
    out = tmp_path / "run"
    result = simulate(
        "example1", "--out", out, "--set", "{simulation: {duration: 2.0}, controller: {gains: {rotation: 0.2}}}"
    )
    assert result.returncode == 0, result.stderr
    assert np.load(out / "trajectory.npz")["time"].shape == (40,)  # 2 s at 50 ms, not the file's 120 s
    from drake_vs.scenario.checks import load_scenario

    layered = load_scenario(DIAGRAMS / "example1.yaml", "{controller: {gains: {rotation: 0.2}}}")
    assert layered.controller.gains.rotation == 0.2 and layered.controller.gains.translation == 0.15  # the file's
    for text, expected in (
        ("{controler: {}}", "--set: invalid scenario: controler"),
        ("[1, 2", "--set: invalid YAML"),
        ("", "--set is empty"),
        ("{simulation: {duration: -1}}", "error: --set: simulation.duration must be positive"),
        ("{simulation: {seed: " + "1" * 4400 + "}}", "--set: line 1: an integer of 4,400 digits"),
    ):
        bad = simulate("example1", "--out", tmp_path / "bad", "--set", text)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert expected in bad.stderr, bad.stderr
        assert not (tmp_path / "bad").exists()
