"""The figures say what a reader of the paper looks for: every state seen, even for one
tick; both ends of every point numbered; the moments that explain the errors marked;
one colour per law."""

import numpy as np
import pytest
from conftest import DIAGRAMS
from matplotlib.figure import Figure

from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.laws import LAWS
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.figures import (
    SEEN_WIDTH,
    _milestones,
    _state_runs,
    draw_camera_view,
    draw_errors,
    draw_state_timeline,
    law_color,
)
from drake_vs.scenario.checks import load_scenario
from drake_vs.scenario.quantities import target_points


@pytest.fixture(scope="module")
def example1():
    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    return scenario, simulate(scenario)


def test_a_state_held_for_one_tick_is_drawn_wide_enough_to_be_seen():
    time = np.arange(3000) * 0.05
    state = np.full(3000, Mode.S1)
    state[1000] = Mode.S2R
    runs = _state_runs(time, state)
    assert runs[Mode.S2R] == [(50.0, pytest.approx(SEEN_WIDTH * 150.0))]  # not 0.05 s, less than a pixel
    assert [start for start, _ in runs[Mode.S1]] == [0.0, pytest.approx(50.05)]


def test_the_state_timeline_has_a_row_per_state_that_occurs(example1):
    _, trajectory = example1
    ax = Figure().subplots()
    draw_state_timeline(ax, trajectory)
    rows = [label.get_text() for label in ax.get_yticklabels()]
    assert rows == [
        Mode(m).name for m in (Mode.S1, Mode.S2R, Mode.S2T, Mode.CONVERGED) if np.any(trajectory.state == m)
    ]
    assert not ax.get_lines()  # bars on their rows, no line jumping between them


def test_both_ends_of_every_point_are_numbered_in_its_colour(example1):
    scenario, trajectory = example1
    ax = Figure().subplots()
    draw_camera_view(ax, trajectory, scenario)
    numbers = [(text.get_text(), text.get_color()) for text in ax.texts]
    n = len(target_points(scenario))
    assert sorted(numbers) == sorted((str(i), f"C{i}") for i in range(n) for _ in range(2))
    labels = ax.get_legend_handles_labels()[1]
    assert "image border" in labels and "outer band A2 ends" in labels


def test_the_errors_mark_convergence_and_the_rotation_only_estimate(example1):
    _, trajectory = example1
    milestones = {what: time for time, _, what in _milestones(trajectory)}
    converged = np.flatnonzero(trajectory.state != Mode.CONVERGED)[-1] + 1
    assert milestones["converged"] == pytest.approx(trajectory.time[converged])
    rotation_only = trajectory.estimate_status == EstimateStatus.NO_TRANSLATION
    assert rotation_only[-1] and milestones["rotation-only estimate"] < trajectory.time[-1]
    axes = Figure().subplots(1, 2)
    draw_errors(axes, trajectory)
    assert len(axes[0].get_lines()) == 1 + len(milestones)


def test_each_law_has_a_colour_of_its_own():
    colours = [law_color(name) for name in LAWS]
    assert len(set(colours)) == len(colours)
    assert law_color("a_law_of_ones_own") == "#7f7f7f"


def test_an_arm_run_draws_the_arm_at_its_start_and_at_its_end():
    from matplotlib.figure import Figure

    from drake_vs.results.figures import draw_path_3d

    scenario = load_scenario(DIAGRAMS / "arm7_example2.yaml")
    scenario.simulation.duration = 1.0
    trajectory = simulate(scenario)
    links = trajectory.arm.link_positions
    assert links.shape[0] == 2 and links.shape[2] == 3
    assert links[0, 0] == pytest.approx(trajectory.arm.base_position)  # the chain starts at the welded base
    assert links[0, -1] == pytest.approx(trajectory.camera_position[0], abs=0.06)  # and ends at the camera's mount
    ax = Figure().add_subplot(projection="3d")
    draw_path_3d(ax, trajectory, scenario)
    assert {"the arm at the start", "the arm at the end"} <= set(ax.get_legend_handles_labels()[1])
