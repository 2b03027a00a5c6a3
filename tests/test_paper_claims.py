"""The claims of Chesi et al. (T-RO 2004), Section IV, on the shipped scenarios."""

import dataclasses

import pytest
from conftest import DIAGRAMS

from drake_vs.diagram import simulate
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
