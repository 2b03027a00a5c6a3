"""Closed-loop robustness on the Diagram, measured on the true poses and projections:
pixel noise, translation finishing before rotation, occlusions, chattering."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS

from drake_vs.core.rotation import rotation_angles
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.summary import count_switches, summarize
from drake_vs.scenario import check_scenario, load_scenario
from drake_vs.scenario.quantities import target_points
from drake_vs.scenario.schema import OcclusionConfig


def _true_errors(trajectory, last: float):
    """Largest true position [m] and rotation [rad] errors over the last `last` seconds."""
    window = trajectory.time >= trajectory.time[-1] - last
    positions = np.linalg.norm(trajectory.camera_position[window], axis=1)
    return positions.max(), rotation_angles(trajectory.camera_rotation[window]).max()


def _with(scenario, **sections):
    return dataclasses.replace(scenario, **sections)


def _controller(scenario, **fields):
    return _with(scenario, controller=dataclasses.replace(scenario.controller, **fields))


def _start(scenario, rotation, position, duration):
    start = dataclasses.replace(scenario.initial_camera, rotation=list(rotation), position=list(position))
    simulation = dataclasses.replace(scenario.simulation, duration=duration)
    scenario = _with(scenario, initial_camera=start, simulation=simulation)
    check_scenario(scenario)
    return scenario


def test_noisy_example2_settles_on_the_goal_with_the_terminal_phase():
    scenario = load_scenario(DIAGRAMS / "example2_noise.yaml")
    scenario.simulation.duration = 160.0
    tr = simulate(scenario)
    summary = summarize(tr, scenario)
    assert summary["fov_kept"] and summary["converged"]
    position, rotation = _true_errors(tr, last=20.0)
    assert position < 2e-3 and rotation < np.radians(0.2)
    assert summary["ticks"]["TERMINAL"] > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_without_the_terminal_phase_noise_keeps_the_camera_within_centimetres(seed):
    """Without the terminal phase the servo keeps millimetres to centimetres of error:
    5 mm from the goal, the essential matrix of 8 points at 0.25 px gives the translation
    a noisy direction, and the camera wanders. Over the noise seeds 0-11 it stayed within
    5 mm in 8 and went to 16-18 mm in 4 (and before the guard and the blended states, in
    8 and to 18-25 mm in 4); it used to reach 37 mm at 260 s. The terminal phase, the
    default with noise, holds it within 2 mm (above)."""
    scenario = _controller(load_scenario(DIAGRAMS / "example2_noise.yaml"), terminal_error=0.0)
    scenario.simulation.seed = seed
    tr = simulate(scenario)
    assert summarize(tr, scenario)["fov_kept"]
    assert _true_errors(tr, last=150.0)[0] < 30e-3


def test_a_start_that_never_leaves_s1_goes_straight_to_the_goal():
    """A roll of 92 deg with a small translation: law (1) moves the centre along a straight
    line, and with the translational speed set by the parallax it stops at the goal
    instead of hopping around it while the roll finishes (path 2x the line before)."""
    scenario = _start(load_scenario(DIAGRAMS / "example2.yaml"), [0.0, 0.0, 1.6], [0.05, 0.03, -0.1], 120.0)
    tr = simulate(scenario)
    summary = summarize(tr, scenario)
    assert set(np.unique(tr.state)) <= {Mode.S1, Mode.CONVERGED}
    assert summary["path_length"] <= 1.05 * summary["straight_line_length"]
    assert summary["converged"]


def test_translation_done_before_rotation_is_no_deadlock():
    """The translation at 1 um with 0.12 rad of rotation left: the estimate is the rotation
    (it used to be DEGENERATE, and the servo held still for good)."""
    scenario = _start(load_scenario(DIAGRAMS / "example2.yaml"), [0.072, -0.072, 0.072], [1e-6, 0.0, -1e-6], 120.0)
    tr = simulate(scenario)
    summary = summarize(tr, scenario)
    assert summary["ticks"]["HOLD"] == 0
    assert summary["converged"]
    position, rotation = _true_errors(tr, last=1.0)
    assert position < 1e-4 and rotation < 1e-3


@pytest.fixture
def twelve_points():
    scenario = load_scenario(DIAGRAMS / "example2_twelve_points.yaml")
    scenario.simulation.duration = 180.0
    return scenario


@pytest.mark.parametrize("hidden", [0, 4])
def test_a_point_occluded_inside_a0_for_40_s_does_not_make_the_camera_retreat(twelve_points, hidden):
    baseline = summarize(simulate(twelve_points), twelve_points)
    twelve_points.camera.occlusions = [OcclusionConfig(20.0, 60.0, [hidden])]
    tr = simulate(twelve_points)
    summary = summarize(tr, twelve_points)
    start_distance = np.linalg.norm(tr.camera_position[0] - target_points(twelve_points).mean(axis=0))
    assert summary["max_distance_to_target"] <= start_distance
    assert summary["converged"] and summary["ticks"]["HOLD"] == 0
    occluded = (tr.time >= 20.0) & (tr.time < 60.0)
    assert np.count_nonzero(tr.state[occluded] == Mode.S3) <= baseline["ticks"]["S3"]


def test_switches_count_law_changes_and_not_entering_or_leaving_converged():
    """CONVERGED carries the law before it; a run starting converged has no law to change."""
    S1, S2R, S3, C = (int(m) for m in (Mode.S1, Mode.S2R, Mode.S3, Mode.CONVERGED))
    cases = {(): 0, (C,): 0, (C, C, S1): 1, (S1, C, S1, C, S1): 0, (S1, C, S2R, C, S3): 2, (S1, S2R, S1): 2}
    for modes, switches in cases.items():
        assert count_switches(np.array(modes, dtype=int)) == switches, modes
    # against the definition, tick by tick, on random sequences
    rng = np.random.default_rng(3)
    for _ in range(50):
        modes = rng.choice([S1, S2R, S3, C], size=int(rng.integers(1, 60)))
        law = modes.copy()
        for k in range(1, len(law)):
            law[k] = law[k - 1] if law[k] == C else law[k]
        assert count_switches(modes) == np.count_nonzero(np.diff(law))


@pytest.mark.parametrize("name, before", [("example2.yaml", 672), ("example2_khat.yaml", 1213)])
def test_the_mode_switches_five_times_less_with_the_same_field_of_view(name, before):
    """The paper's law switched 672 and 1213 times on these runs, closest approach to the
    border 6.2 and 5.0 px; with the band hysteresis and the dwell it switches at least five
    times less, and every point stays in view."""
    scenario = load_scenario(DIAGRAMS / name)
    summary = summarize(simulate(scenario), scenario)
    assert summary["switches"] <= before / 5
    assert summary["fov_kept"] and summary["min_margin_px"] > 0
    assert summary["assumption_1_held"]


def test_a_wrong_k_hat_does_not_stall_near_the_goal():
    """K_hat 20 % off: near the goal the tracked essential fit used to drift into a
    minimum with parallax angles of both signs, whose mean (the translational speed) and
    rotation are zero, and the camera stopped 11 mm and 0.8 deg from the goal."""
    from drake_vs.sweep import Trial, load_sweep, trial_scenario

    sweep, bases = load_sweep(DIAGRAMS / "sweep_calibration.yaml")

    base = bases[""]
    scenario = trial_scenario(base, sweep, Trial(95, "switching", 0.2, 0.0, 0))
    tr = simulate(scenario)
    summary = summarize(tr, scenario)
    assert summary["converged"] and summary["fov_kept"]
    position, rotation = _true_errors(tr, last=1.0)
    assert position < 1e-3 and rotation < 1e-3
