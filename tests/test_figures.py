"""The figures say what a reader of the paper looks for: every state seen, even for one
tick; both ends of every point numbered, no number on another; the twist's six
components; the path to scale; the moments that explain the errors marked, and the same
convergence as the summary's; one colour per law, and colours every reader tells apart;
no text cut off at the figure's edge; and a Meshcat replay framed on the run."""

import colorsys
import dataclasses
import struct

import numpy as np
import pytest
from conftest import DIAGRAMS
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from matplotlib.text import Text
from pydrake.geometry import Meshcat

from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.laws import LAWS
from drake_vs.core.switching import Mode
from drake_vs.diagram import simulate
from drake_vs.results.benchmark_report import heatmap
from drake_vs.results.figures import (
    A1_COLOR,
    A2_COLOR,
    FIGURES,
    SEEN_WIDTH,
    _milestones,
    _state_runs,
    camera_view_figure,
    draw_camera_view,
    draw_errors,
    draw_path_3d,
    draw_state_timeline,
    errors_figure,
    law_color,
    path_3d_figure,
    shown_states,
    velocities_figure,
)
from drake_vs.results.report import convergence_times_figure, outcomes_figure
from drake_vs.results.summary import summarize
from drake_vs.scenario.checks import load_scenario
from drake_vs.scenario.quantities import target_points
from drake_vs.scenario.spec import servo_spec
from drake_vs.systems.meshcat_view import ROOT


@pytest.fixture(scope="module")
def example1():
    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    return scenario, simulate(scenario)


@pytest.fixture(scope="module")
def short_run():
    """Example 1 for 8 s: not converged, its errors within a decade."""
    scenario = load_scenario(DIAGRAMS / "example1.yaml")
    scenario.simulation.duration = 8.0
    return scenario, simulate(scenario)


@pytest.fixture(scope="module")
def arm_run():
    scenario = load_scenario(DIAGRAMS / "arm7_example2.yaml")
    scenario.simulation.duration = 1.0
    return scenario, simulate(scenario)


@pytest.fixture(scope="module")
def example2_start():
    """Example 2's first 10 s: its points 2 and 3 start 2 px apart."""
    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    scenario.simulation.duration = 10.0
    return scenario, simulate(scenario)


def _sweep_rows(trials: int) -> list[dict]:
    """A results table's rows (the columns the sweep's figures read): two laws, one failing beyond 90 deg."""
    angles = np.random.default_rng(0).uniform(0.0, 180.0, trials)
    rows = []
    for law in ("switching", "pbvs"):
        for k, angle in enumerate(angles):
            ok = str(law == "switching" or angle < 90.0)
            rows.append({"trial": str(k), "law": law, "start_angle_deg": str(angle), "converged": ok})
            rows[-1] |= {"fov_kept": ok, "time_to_converge": str(60.0 + angle / 3) if ok == "True" else ""}
    return rows


def _benchmark_rows() -> list[dict]:
    """A benchmark's rows (the columns the heatmap reads), every share from 0 to 1 in fifths."""
    rows = []
    for family in range(6):
        for j, law in enumerate(("switching", "pbvs", "ibvs", "cbf")):
            for k in range(5):
                ok = str(k < (family + j) % 6)
                rows.append({"family": f"family {family}", "variant": "nominal", "law": law, "task": str(family)})
                rows[-1] |= {"converged": ok, "fov_kept": ok}
    return rows


def _drawn_texts(fig, monkeypatch) -> list:
    """(text, window extent) of every non-empty text drawn when fig is drawn."""
    drawn, draw = [], Text.draw

    def recording(text, renderer):
        draw(text, renderer)
        if text.get_visible() and text.get_text().strip():
            drawn.append((text.get_text(), text.get_window_extent(renderer)))  # where it is drawn (3-D: projected)

    monkeypatch.setattr(Text, "draw", recording)
    FigureCanvasAgg(fig).draw()
    monkeypatch.undo()
    return drawn


def test_no_figure_cuts_off_a_text(short_run, example1, arm_run, monkeypatch):
    scenario, trajectory = short_run
    figures = {name: figure(trajectory, scenario) for name, figure in FIGURES.items() if name != "camera_frames.png"}
    scenario, trajectory = example1
    every_state = np.array(list(Mode))[np.arange(len(trajectory.time)) * len(Mode) // len(trajectory.time)]
    every_state[-100:] = Mode.CONVERGED  # the longest legend of states: every one of them
    every_state = dataclasses.replace(trajectory, state=every_state)
    figures["velocities.png, every state"] = velocities_figure(every_state, scenario)
    figures["states.png, every state"] = FIGURES["states.png"](every_state, scenario)
    figures["arm path_3d.png"] = path_3d_figure(arm_run[1], arm_run[0])
    figures["arm velocities.png"] = velocities_figure(arm_run[1], arm_run[0])
    figures["outcomes.png"] = outcomes_figure(_sweep_rows(6))
    figures["outcomes.png, 1000 trials"] = outcomes_figure(_sweep_rows(1000))
    figures["convergence_times.png"] = convergence_times_figure(_sweep_rows(6))
    figures["heatmap.png"] = heatmap(_benchmark_rows())
    for name, fig in figures.items():
        texts = _drawn_texts(fig, monkeypatch)
        assert texts, name
        frame = fig.bbox
        cut = [t for t, box in texts if box.x0 < frame.x0 - 1 or box.y0 < frame.y0 - 1 or box.x1 > frame.x1 + 1]
        cut += [t for t, box in texts if box.y1 > frame.y1 + 1]
        assert not cut, f"{name}: {cut}"


def test_the_velocities_draw_the_twist_s_six_components(short_run):
    scenario, trajectory = short_run
    _, v_ax, omega_ax = velocities_figure(trajectory, scenario).axes
    for ax, twist, name, unit in (
        (v_ax, trajectory.v, "v", "[m/s]"),
        (omega_ax, trajectory.omega, "\\omega", "[rad/s]"),
    ):
        lines = {line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")}
        assert list(lines) == [f"${name}_{axis}$" for axis in "xyz"]
        for k, line in enumerate(lines.values()):
            assert np.array_equal(line.get_ydata(), twist[:, k])  # signed: backing off is v_z < 0
        assert ax.get_ylabel().endswith(unit)
        assert ax.get_legend() is not None


def test_the_path_is_drawn_to_scale(example1):
    scenario, trajectory = example1
    ax = path_3d_figure(trajectory, scenario).axes[0]
    assert ax.get_aspect() == "equal"
    spans = np.ptp([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()], axis=1)
    assert spans == pytest.approx(np.full(3, spans[0]))
    assert np.asarray(ax.get_box_aspect()) / spans == pytest.approx(np.full(3, ax.get_box_aspect()[0] / spans[0]))


def test_no_two_point_numbers_overlap(example1, example2_start):
    for scenario, trajectory in (example1, example2_start):
        fig = camera_view_figure(trajectory, scenario)
        FigureCanvasAgg(fig).draw()
        boxes = [text.get_window_extent() for text in fig.axes[0].texts]
        assert len(boxes) == 2 * len(target_points(scenario))
        overlapping = [(a, b) for a in range(len(boxes)) for b in range(a) if boxes[a].overlaps(boxes[b])]
        assert not overlapping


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


def test_the_figures_converge_when_the_summary_does(example1):
    scenario, trajectory = example1
    settle = scenario.controller.settle_time
    final = np.flatnonzero(trajectory.state != Mode.CONVERGED)[-1] + 1
    state = trajectory.state.copy()
    state[final - 40 : final - 1 : 3] = Mode.CONVERGED  # below the threshold now and then before it settles
    flickering = dataclasses.replace(trajectory, state=state)
    reported = summarize(flickering, scenario)["time_to_converge"]
    shown = shown_states(flickering, settle)
    assert trajectory.time[np.flatnonzero(shown == Mode.CONVERGED)[0]] == reported  # the strip starts there
    assert {what: t for t, _, what in _milestones(flickering, settle)}["converged"] == reported
    state = trajectory.state.copy()
    state[final:-10] = Mode.S1  # converged only over the last 10 ticks
    brief = dataclasses.replace(trajectory, state=state)
    assert not summarize(brief, scenario)["converged"]  # 10 ticks, less than the settle time
    assert not np.any(shown_states(brief, settle) == Mode.CONVERGED)
    assert "converged" not in {what for _, _, what in _milestones(brief, settle)}


def test_both_ends_of_every_point_are_numbered_in_its_colour(example1):
    scenario, trajectory = example1
    ax = Figure().subplots()
    draw_camera_view(ax, trajectory, scenario)
    numbers = [(text.get_text(), text.get_color()) for text in ax.texts]
    n = len(target_points(scenario))
    assert sorted(numbers) == sorted((str(i), f"C{i}") for i in range(n) for _ in range(2))
    labels = ax.get_legend_handles_labels()[1]
    assert "image border" in labels and "A2, the outer band (5 px)" in labels and "A1, the inner band (5 px)" in labels


def test_the_camera_view_shades_the_bands_names_the_run_and_shows_the_way(short_run):
    scenario, trajectory = short_run
    ax = camera_view_figure(trajectory, scenario).axes[0]
    shaded = {patch.get_label(): patch.get_facecolor() for patch in ax.patches if patch.get_fill()}
    assert np.allclose(shaded["A2, the outer band (5 px)"][:3], [int(A2_COLOR[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    assert np.allclose(shaded["A1, the inner band (5 px)"][:3], [int(A1_COLOR[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    title = ax.get_title()
    assert (
        title.startswith("switching law from θ = [15, 30, −22]°, c = [−100, 24, −10] cm") and "not converged" in title
    )
    ended = [line for line in ax.get_lines() if line.get_label() == "where it ended (not converged)"]
    assert len(ended) == 1 and np.allclose(ended[0].get_xydata()[0], trajectory.image_points[-1, 0])
    assert sum(isinstance(patch, FancyArrowPatch) for patch in ax.patches) == 3 * len(target_points(scenario))


def test_the_errors_mark_convergence_and_the_rotation_only_estimate(example1):
    scenario, trajectory = example1
    milestones = {what: time for time, _, what in _milestones(trajectory, scenario.controller.settle_time)}
    converged = np.flatnonzero(trajectory.state != Mode.CONVERGED)[-1] + 1
    assert milestones["converged"] == pytest.approx(trajectory.time[converged])
    rotation_only = trajectory.estimate_status == EstimateStatus.NO_TRANSLATION
    assert rotation_only[-1] and milestones["rotation-only estimate"] < trajectory.time[-1]
    axes = Figure().subplots(1, 3)
    draw_errors(axes, trajectory, scenario=scenario)
    assert len(axes[0].get_lines()) == 1 + len(milestones)
    threshold = [line for line in axes[2].get_lines() if line.get_label().startswith("stop threshold")]
    assert len(threshold) == 1 and threshold[0].get_ydata()[0] == servo_spec(scenario).stop_threshold
    assert np.array_equal(axes[2].get_lines()[0].get_ydata(), trajectory.image_error)


def test_a_rotation_only_estimate_at_the_very_end_is_not_marked(example1):
    scenario, trajectory = example1
    status = np.full(len(trajectory.time), EstimateStatus.OK)
    status[-len(status) // 50 :] = EstimateStatus.NO_TRANSLATION  # the last 2 %
    late = dataclasses.replace(trajectory, estimate_status=status)
    assert "rotation-only estimate" not in {what for _, _, what in _milestones(late, scenario.controller.settle_time)}


def test_the_error_ticks_read_on_a_short_run(short_run):
    scenario, trajectory = short_run
    fig = errors_figure(trajectory, scenario)
    FigureCanvasAgg(fig).draw()
    for ax in fig.axes:
        low, high = ax.get_ylim()
        labels = [t.get_text() for t in ax.yaxis.get_majorticklabels() if low <= t.get_position()[1] <= high]
        assert len(labels) >= 2 and all(float(label) > 0 for label in labels)  # plain numbers, not 9 x 10^2


def test_the_sweep_outcomes_are_a_line_per_law_at_any_number_of_trials():
    for trials in (6, 1000):
        rows = _sweep_rows(trials)
        fig = outcomes_figure(rows)
        assert len(fig.axes) == 1 and fig.get_size_inches()[1] < 6
        ax = fig.axes[0]
        pbvs = sum(row["converged"] == "True" for row in rows if row["law"] == "pbvs")
        labels = [container.get_label() for container in ax.containers]
        assert labels == [f"switching: {trials}/{trials}", f"pbvs: {pbvs}/{trials}"]  # a line per law, with counts
        counts = [int(label.get_text().split("\n")[1]) for label in ax.get_xticklabels()]
        assert sum(counts) == trials  # each bin's trials under it


def _luminance(rgb) -> float:
    c = np.asarray(rgb[:3], float)
    return float(np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4) @ (0.2126, 0.7152, 0.0722))


def test_the_heatmap_is_not_red_green_and_its_counts_are_legible():
    fig = heatmap(_benchmark_rows())
    for ax in fig.axes[:2]:
        (image,) = ax.get_images()
        colours = image.cmap(np.linspace(0, 1, 64))
        hues = [360 * colorsys.rgb_to_hsv(*colours[k, :3])[0] for k in (0, -1)]
        reddish, greenish = [h < 30 or h > 330 for h in hues], [75 < h < 165 for h in hues]
        assert not (any(reddish) and any(greenish))  # not from red to green
        assert np.all(np.diff([_luminance(c) for c in colours]) > 0)  # lighter with the share: read without hue
        for text in ax.texts:
            j, i = text.get_position()
            cell, ink = (
                _luminance(image.to_rgba(image.get_array()[int(i), int(j)])),
                _luminance(to_rgb(text.get_color())),
            )
            ratio = (max(cell, ink) + 0.05) / (min(cell, ink) + 0.05)
            assert ratio >= 4.5, (text.get_text(), ratio)  # WCAG AA for text


def test_the_meshcat_view_is_framed_on_the_run_and_draws_its_trail():
    scenario = load_scenario(DIAGRAMS / "example2.yaml")
    scenario.simulation.duration = 4.0
    meshcat = Meshcat()
    simulate(scenario, meshcat=meshcat)
    for path in ("/Grid", "/Axes", "/Background"):
        assert meshcat._GetPackedProperty(path, "visible").endswith(b"\xc2")  # msgpack false: hidden
    assert meshcat.HasPath(f"{ROOT}/desired_pose/frustum") and meshcat.HasPath(f"{ROOT}/initial_pose/frustum")
    packed = meshcat._GetPackedObject(f"{ROOT}/target/0")
    (radius,) = struct.unpack(">d", packed[packed.index(b"radius\xcb") + 7 :][:8])
    assert radius > 0.02 * np.ptp(target_points(scenario), axis=0).max()  # seen, not a 2 px dot
    pieces = [meshcat._GetPackedTransform(f"{ROOT}/trail/{k}") for k in range(3)]
    assert all(pieces) and len(set(pieces)) == 3  # the trail follows the camera, piece by piece


def test_each_law_has_a_colour_of_its_own():
    colours = [law_color(name) for name in LAWS]
    assert len(set(colours)) == len(colours)
    assert law_color("a_law_of_ones_own") == "#7f7f7f"


def test_an_arm_run_draws_the_arm_upright_from_its_marked_base(arm_run):
    scenario, trajectory = arm_run
    links = trajectory.arm.link_positions
    assert links.shape[0] == 2 and links.shape[2] == 3
    assert links[0, 0] == pytest.approx(trajectory.arm.base_position)  # the chain starts at the welded base
    assert links[0, -1] == pytest.approx(trajectory.camera_position[0], abs=0.06)  # and ends at the camera's mount
    ax = Figure().add_subplot(projection="3d")
    draw_path_3d(ax, trajectory, scenario)
    drawn = dict(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
    assert {"the arm at the start", "the arm at the end", "the arm's base (origin of B)"} <= set(drawn)
    start = np.array(drawn["the arm at the start"].get_data_3d()).T
    assert start[0] == pytest.approx(np.zeros(3), abs=1e-9)  # in the base's frame B, from its origin
    up = trajectory.arm.base_rotation.T @ -np.asarray(scenario.robot.gravity)
    assert up / np.linalg.norm(up) == pytest.approx([0, 0, 1], abs=1e-9)  # whose +z is up
    assert "frame B of the arm's base" in ax.get_title()
