"""The claims of Chesi et al. (T-RO 2004), Section IV, on the shipped scenarios."""

import dataclasses

import numpy as np
import pytest
from conftest import DIAGRAMS

from drake_vs.diagram import simulate
from drake_vs.results.claims import zero_and_back
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario


def run(name, law=None):
    scenario = load_scenario(DIAGRAMS / name)
    if law:
        scenario.controller = dataclasses.replace(scenario.controller, law=law)
    return summarize(simulate(scenario), scenario)


@pytest.fixture(scope="module")
def example1():
    return run("example1.yaml")


@pytest.fixture(scope="module")
def example2():
    return run("example2.yaml")


def test_example1_never_backs_off_and_follows_a_straight_line(example1):
    assert example1["ticks"]["S3"] == 0
    assert example1["path_length"] <= 1.01 * example1["straight_line_length"]


def test_example1_keeps_every_point_in_view_and_converges(example1):
    assert example1["fov_kept"]
    assert example1["converged"]
    assert example1["final_position_error"] < 5e-3  # m
    assert example1["final_rotation_error"] < 5e-3  # rad


def test_example1_switches_in_the_bands_like_figure_2(example1):
    # Fig. 2's interval F: some points reach A1 and the law switches away from S1.
    assert example1["ticks"]["S2R"] + example1["ticks"]["S2T"] > 0


def test_example2_backs_off_keeps_every_point_in_view_and_converges(example2):
    assert example2["ticks"]["S3"] > 0
    assert example2["fov_kept"]
    assert example2["converged"]
    assert example2["final_position_error"] < 5e-3


def test_example2_satisfies_assumption_1(example2):
    assert example2["assumption_1_held"]
    assert example2["max_tick_shift_px"] <= 5.0


def test_example2_with_wrong_intrinsics_still_keeps_every_point_and_converges():
    summary = run("example2_khat.yaml")
    assert summary["fov_kept"]
    assert summary["converged"]
    assert summary["ticks"]["S3"] > 0


def test_pbvs_baseline_loses_points_in_example2():
    summary = run("example2.yaml", law="pbvs")
    assert not summary["fov_kept"]
    assert not summary["converged"]
    assert summary["ticks"]["HOLD"] > 0  # a lost point leaves fewer than 8: the servo stops


def test_ibvs_baseline_runs_on_the_same_start():
    summary = run("example2.yaml", law="ibvs")
    assert summary["ticks"]["S1"] > 0
    assert not summary["converged"]  # IBVS cannot undo a 146 deg rotation here


def test_the_example_points_start_where_the_scenario_files_say():
    """Inside A0 in the desired view (>= 56 px from the border), and in both initial views
    >= 19 px from it but for Example 1's fourth point, in A1 (5.6 px)."""
    from drake_vs.core.camera import border_distance, project
    from drake_vs.scenario.quantities import desired_view, initial_pose, target_points, true_intrinsics

    starts = {}
    for name in ("example1", "example2"):
        s = load_scenario(DIAGRAMS / f"{name}.yaml")
        starts[name] = border_distance(project(target_points(s), initial_pose(s), true_intrinsics(s))[0], 320, 200)
        assert border_distance(desired_view(s), 320, 200).min() >= 56.0
    assert starts["example1"][3] == pytest.approx(5.6, abs=0.05)
    assert min(np.delete(starts["example1"], 3).min(), starts["example2"].min()) >= 19.0


@pytest.fixture(scope="module")
def example2_run():
    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    trajectory = simulate(scenario)
    return trajectory, summarize(trajectory, scenario)


def test_example2_does_not_chatter(example2_run):
    """The paper's stated drawback, removed at Example 2's shipped settings: at most 30
    switches and at most three falls of the rotation to zero and back within a second
    (106 and 48 with the hard zeros, the dwell alone and no acceleration bound)."""
    trajectory, summary = example2_run
    assert summary["switches"] <= 30
    assert zero_and_back(trajectory.omega, 0.05) <= 3
    assert summary["converged"] and summary["fov_kept"] and summary["ticks"]["S3"] > 0
    assert summary["peak_commanded_acceleration_rotation"] <= 2.0 + 1e-9  # the bound on by default


def test_the_zero_and_back_count_counts_what_it_says():
    omega = np.zeros((10, 3))
    omega[[0, 1, 4, 5, 9]] = 0.1  # at zero over ticks 2-3 (back at 4) and 6-8 (back at 9)
    assert zero_and_back(omega, 0.05) == 2
    assert zero_and_back(omega, 0.05, within=0.12) == 1
