"""The law interface and the laws written against it: the layout of the tick's vectors,
the registry and the CBF filter around any law, 2 1/2 D servoing, and a law of one's
own run from a scenario file."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from conftest import DIAGRAMS, ROOT
from pydrake.math import RigidTransform

from drake_vs.core import laws
from drake_vs.core.camera import normalize, project
from drake_vs.core.laws import find_law, two_half_d
from drake_vs.core.motion import integrate_body_twist
from drake_vs.core.servo import COMMAND, ESTIMATE, Command, Estimate, ServoCore, law_view
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario, servo_spec
from drake_vs.scenario.quantities import cbf_config, initial_pose, target_points, true_intrinsics

SIMULATE = ROOT / "diagrams" / "simulate.py"


def _scenario(name="example2.yaml", **controller):
    s = load_scenario(DIAGRAMS / name)
    s.controller = dataclasses.replace(s.controller, **controller)
    return s


def _first_view(s):
    """(spec, view) of the first tick from the scenario's initial camera, exact pixels."""
    spec = servo_spec(s)
    core = ServoCore(spec)
    pixels, _ = project(target_points(s), initial_pose(s), true_intrinsics(s))
    est = core.advance(pixels, np.ones(spec.n, bool))
    return spec, law_view(spec, est, Command.initial(spec.n, spec.history, spec.period), 0.0)


def test_the_layout_generates_the_offsets_the_logged_vectors_have():
    # trajectory.npz of earlier versions holds these vectors: their offsets must not move.
    fixed = {"status": 0, "r": 1, "t_dir": 4, "image_error": 9, "has_fit": 10, "fit_R": 11, "exposure": 24, "t": 27}
    assert {name: getattr(ESTIMATE, name).fixed for name in fixed} == fixed
    assert ESTIMATE.seen.slice(8) == slice(30 + 3 * 8, 30 + 4 * 8)
    assert ESTIMATE.predicted.slice(8) == slice(30 + 6 * 8, 30 + 8 * 8)  # appended: older offsets stay
    assert Estimate.size(8) == ESTIMATE.size(8) == 30 + 8 * 8 and ESTIMATE.points(ESTIMATE.size(12)) == 12
    assert (COMMAND.twist.fixed, COMMAND.mode.fixed, COMMAND.estimate.fixed) == (0, 6, 7)
    assert COMMAND.scale.slice(8).start == 7 + Estimate.size(8)  # the twist's scaling after the estimate
    assert Command.size(8, 10) == 7 + Estimate.size(8) + 2 + 1 + 6 * 9


def test_the_cbf_filter_wraps_any_law_and_todays_names_keep_working():
    assert find_law("cbf").filters == "pbvs" and find_law("cbf_ibvs").filters == "ibvs"
    for name in ("switching", "two_half_d"):
        law = find_law(f"cbf_{name}")
        assert law.filters == name and law.step is laws.LAWS[name].step
        assert servo_spec(_scenario(law=f"cbf_{name}")).barrier is not None
    assert find_law("cbf_cbf") is None and find_law("magic") is None
    assert "cbf_switching" in laws.NAMES and "cbf_magic" not in laws.NAMES


def test_the_filtered_switching_law_keeps_its_margin():
    s = _scenario(law="cbf_switching")
    summary = summarize(simulate(s), s)
    assert summary["fov_kept"] and summary["converged"]
    assert summary["min_margin_px"] >= cbf_config(s).margin - 0.5


def test_two_half_d_takes_the_depth_ratio_free_of_scale_from_the_estimate():
    """The estimate's depth of each point over its desired depth is the true Z / Z*,
    whatever the scale of the desired depths."""
    s = _scenario(law="two_half_d")
    spec, view = _first_view(s)
    X_CW = initial_pose(s).inverse()
    true_depths = (X_CW.rotation().matrix() @ target_points(s).T).T[:, 2] + X_CW.translation()[2]
    np.testing.assert_allclose(view.depths / spec.depths_desired, true_depths / target_points(s)[:, 2], rtol=1e-6)


def test_two_half_d_makes_the_reference_points_extended_coordinates_decay():
    s = _scenario(law="two_half_d")
    spec, view = _first_view(s)
    m = normalize(view.pixels, spec.K_hat_inv)
    use = np.ones(spec.n, bool)
    p, Z, p_d, Z_d = two_half_d.reference(m, view.depths, spec.m_desired, spec.depths_desired, use)
    twist = two_half_d.two_half_d_twist(p, Z, p_d, Z_d, view.r, 0.1, 0.1)
    P = Z * np.append(p, 1.0)
    dt = 1e-4
    X = integrate_body_twist(RigidTransform(), twist, dt).inverse()
    P_next = X.rotation().matrix() @ P + X.translation()
    e = np.append(p - p_d, np.log(Z / Z_d))
    e_next = np.append(P_next[:2] / P_next[2] - p_d, np.log(P_next[2] / Z_d))
    np.testing.assert_allclose((e_next - e) / dt, -0.1 * e, atol=1e-4)


def test_two_half_d_on_one_target_point_holds_while_that_point_is_not_seen():
    s = _scenario(law="two_half_d")
    s.controller.two_half_d = two_half_d.TwoHalfDConfig(reference_point=3)
    spec, view = _first_view(s)
    mode, twist, _ = two_half_d.step(spec, spec.params, view, np.zeros(0))
    assert mode == Mode.S1 and np.linalg.norm(twist) > 0
    hidden = view._replace(consistent=np.arange(spec.n) != 3)
    mode, twist, _ = two_half_d.step(spec, spec.params, hidden, np.zeros(0))
    assert mode == Mode.HOLD and not twist.any()


def test_a_law_of_ones_own_runs_from_a_scenario_file():
    """The README's worked law (diagrams/saturated_ibvs.py), named by own_law.yaml."""
    s = load_scenario(DIAGRAMS / "own_law.yaml")
    assert s.controller.law == "saturated_ibvs" and servo_spec(s).params.max_translation == 0.005
    trajectory = simulate(s)
    summary = summarize(trajectory, s)
    assert summary["fov_kept"] and summary["converged"] and summary["law"] == "saturated_ibvs"
    # saturated at the start, by the law's own parameters
    assert np.linalg.norm(trajectory.omega, axis=1).max() == pytest.approx(0.02, rel=1e-9)
    assert np.linalg.norm(trajectory.v, axis=1).max() == pytest.approx(0.005, rel=1e-9)


def refused_in_one_line(tmp_path, text, expected) -> None:
    """Asserts that the simulate command refuses the scenario `text` with one line that
    contains `expected`, exit status 2, and writes nothing."""
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    result = subprocess.run(
        [sys.executable, str(SIMULATE), str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr and expected in lines[0], result.stderr
    assert not (tmp_path / "out").exists()


def compiles_nothing_more(s, kernels) -> None:
    """Asserts that after compile_servo (one step of the core), a run of `s` compiles
    none of the kernels again."""
    from drake_vs.scenario import compile_servo

    s.simulation.duration = 0.5
    compile_servo(s)
    before = [len(kernel.signatures) for kernel in kernels]
    simulate(s)
    assert [len(kernel.signatures) for kernel in kernels] == before


EXAMPLE2 = (DIAGRAMS / "example2.yaml").read_text()
OWN = (
    (DIAGRAMS / "own_law.yaml")
    .read_text()
    .replace("law_file: saturated_ibvs.py", f"law_file: {DIAGRAMS}/saturated_ibvs.py")
)


@pytest.mark.parametrize(
    "text, expected",
    [
        (EXAMPLE2.replace("law: switching", "law: two_half_d\n  two_half_d: {reference_point: 8}"), "reference_point"),
        (EXAMPLE2.replace("law: switching", "law: switching\n  law_parameters: {a: 1}"), "law_parameters"),
        (OWN.replace("max_rotation: 0.02", "max_spin: 0.02"), "law_parameters: the law saturated_ibvs takes"),
        (OWN.replace("max_rotation: 0.02", "max_rotation: -0.02"), "must be positive"),
        (OWN.replace(f"{DIAGRAMS}/saturated_ibvs.py", f"{DIAGRAMS}/example2.yaml"), "law_file"),
        (OWN.replace(f"{DIAGRAMS}/saturated_ibvs.py", "/nonexistent/law.py"), "law.py"),
        (OWN.replace(f"{DIAGRAMS}/saturated_ibvs.py", f"{DIAGRAMS}/__init__.py"), "defines no LAW"),
    ],
)
def test_bad_law_parameters_get_one_line_and_exit_2(tmp_path, text, expected):
    refused_in_one_line(tmp_path, text, expected)


def test_a_two_half_d_run_compiles_no_kernel_that_compile_servo_did_not():
    from drake_vs.core import layout, servo

    kernels = (servo._estimate, servo.brought_forward, layout.span, two_half_d.reference, two_half_d.two_half_d_twist)
    compiles_nothing_more(_scenario(law="two_half_d"), kernels)


def test_the_readmes_worked_law_is_the_file_the_test_runs():
    law = (DIAGRAMS / "saturated_ibvs.py").read_text().rstrip("\n")
    assert f"```python\n{law}\n```" in (ROOT / "docs" / "laws.md").read_text()
    assert 40 <= len(law.splitlines()) <= 80


def test_partitioned_features_in_closed_form():
    from drake_vs.core.laws.partitioned import segment_angle, spread

    rng = np.random.default_rng(3)
    m_desired = rng.uniform(-0.3, 0.3, (8, 2))
    for phi in (0.3, 2.8, -3.0):  # the view turned by phi: turned back by -phi, the short way
        c, s = np.cos(phi), np.sin(phi)
        m = m_desired @ np.array([[c, s], [-s, c]])
        assert segment_angle(m, m_desired) == pytest.approx(-phi, abs=1e-12)
    assert spread(2.0 * m_desired + 0.1) == pytest.approx(2.0 * spread(m_desired), rel=1e-12)


def test_partitioned_ibvs_turns_160_degrees_about_the_optical_axis_without_the_retreat():
    """IBVS's classic failure: its camera backs away from a rotation about the optical
    axis (Chaumette, 1998); the partitioned law turns in place."""
    runs = {}
    for law in ("ibvs", "partitioned"):
        s = _scenario(law=law)
        s.initial_camera.rotation = [0.0, 0.0, np.radians(160.0)]
        s.initial_camera.position = [0.0, 0.0, 0.0]
        runs[law] = summarize(simulate(s), s)
    part, ibvs = runs["partitioned"], runs["ibvs"]
    assert part["converged"] and part["fov_kept"]
    start = float(np.linalg.norm(target_points(s).mean(axis=0)))
    assert part["max_distance_to_target"] < start + 0.1  # no retreat: it stays where it started
    assert ibvs["max_distance_to_target"] > start + 0.5 or not ibvs["converged"]


def test_the_switching_laws_compiled_tick_is_its_step():
    """The switching law's tick (one kernel) and the core's view, step and command give
    the same vectors, tick for tick, on Example 2 under noise (Table I, the dwell and the
    terminal phase all met), with an occluded point for 2 s."""
    s = load_scenario(DIAGRAMS / "example2_noise.yaml")
    fast = servo_spec(s)
    slow = dataclasses.replace(fast)
    slow.__dict__["servo_law"] = dataclasses.replace(fast.servo_law, tick=None)  # the cached property, set
    cores = [ServoCore(fast), ServoCore(slow)]
    X, rng = initial_pose(s), np.random.default_rng(0)
    modes = set()
    for k in range(2400):
        pixels, _ = project(target_points(s), X, true_intrinsics(s))
        pixels += rng.normal(scale=0.25, size=pixels.shape)
        visible = np.ones(len(pixels), bool)
        visible[3] = not 400 <= k < 440
        for core in cores:
            core.advance(pixels, visible)
        np.testing.assert_array_equal(cores[0].command, cores[1].command)
        np.testing.assert_array_equal(cores[0].memory, cores[1].memory)
        mode, twist = Command.split(cores[0].command)
        modes.add(mode)
        X = integrate_body_twist(X, twist, fast.period)
    assert {Mode.S1, Mode.S2R, Mode.S3, Mode.TERMINAL, Mode.CONVERGED} <= modes


@pytest.mark.parametrize("law", ["switching", "pbvs", "cbf", "ibvs", "partitioned"])
@pytest.mark.parametrize("rotation", [[0.0, 0.0, 1.5708], [0.0, 0.21, 0.0]], ids=["optical_axis_90", "pan_12"])
def test_a_pure_rotation_through_a_wrong_k_hat_converges(law, rotation):
    """No parallax and K_hat 10 % off: the laws on the pose servo the homography's
    rotation (EstimateStatus.HOMOGRAPHY) and those on the image the points, and every one
    converges on the true camera with every point kept (each held still before)."""
    s = _scenario(law=law, stop_error=2e-4)  # the benchmark's: about 0.06 px
    s.camera.K_estimate = [[352.0, 0.0, 150.0], [0.0, 185.0, 108.0], [0.0, 0.0, 1.0]]
    s.initial_camera.rotation, s.initial_camera.position = rotation, [0.0, 0.0, 0.0]
    s.simulation.duration = 200.0
    tr = simulate(s, until_settled=True)
    summary = summarize(tr, s)
    assert summary["converged"] and summary["fov_kept"]
    assert summary["final_rotation_error"] < 2e-3 and summary["ticks"]["HOLD"] == 0
    if law != "ibvs" and law != "partitioned":
        assert summary["estimates"]["HOMOGRAPHY"] > 0
