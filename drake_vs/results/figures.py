"""The panels of the paper's Figs. 2 and 3, drawn from a run's trajectory."""

from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter
from matplotlib.transforms import Bbox, offset_copy

from drake_vs.core.camera import split_measurement
from drake_vs.core.detection import detect_markers
from drake_vs.core.estimation import EstimateStatus
from drake_vs.core.laws import law_order
from drake_vs.core.rotation import rotation_angles
from drake_vs.core.switching import Mode
from drake_vs.results.png import save_png
from drake_vs.scenario.quantities import desired_view, image_bands, target_points
from drake_vs.scenario.spec import servo_spec

MODE_COLORS = {
    Mode.CONVERGED: "#4daf4a",
    Mode.S1: "#a6a6a6",
    Mode.S2R: "#377eb8",
    Mode.S2T: "#e6ab02",
    Mode.S3: "#e41a1c",
    Mode.HOLD: "#404040",
    Mode.TERMINAL: "#984ea3",
    Mode.FILTERED: "#ff7f00",
    Mode.FALLBACK: "#a65628",
}
# What each state commands: the laws of Table I, and the states around them.
MODE_LABELS = {
    Mode.S1: "S1: full PBVS, law (1)",
    Mode.S2R: "S2R: rotation only, law (3)",
    Mode.S2T: "S2T: translation only, law (4)",
    Mode.S3: "S3: backward motion, law (5)",
    Mode.TERMINAL: "TERMINAL: IBVS finish",
    Mode.CONVERGED: "CONVERGED: at the goal, settled",
    Mode.HOLD: "HOLD: too few points",
    Mode.FILTERED: "FILTERED: CBF changed the twist",
    Mode.FALLBACK: "FALLBACK: no CBF solution, law (5)",
}
# One colour per law, in every figure that tells laws apart (tab10, in registration order).
LAW_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
# The colours of a frame's x, y and z axes (and of a twist's components), in every figure.
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
# The bands shaded as docs/bands.png shades them; a CBF law's margin.
A2_COLOR, A1_COLOR, MARGIN_COLOR = "#e8a0a0", "#f3d9a4", "#fdd0a2"
SEEN_WIDTH = 0.004  # a run of one state is drawn at least this fraction of the time axis wide
LATE = 0.95  # a rotation-only estimate from this fraction of the run on explains nothing, and is not marked
ARROWS = (0.2, 0.5, 0.8)  # where along each image trajectory (fraction of its length) an arrowhead shows the way
# Where a point's number may go beside its marker, tried in order: offset [pt], alignment.
LABEL_PLACES = (
    (5, 3, "left", "bottom"),
    (-5, 3, "right", "bottom"),
    (5, -3, "left", "top"),
    (-5, -3, "right", "top"),
    (0, 7, "center", "bottom"),
    (0, -7, "center", "top"),
    (8, 0, "left", "center"),
    (-8, 0, "right", "center"),
)
MARKER_SIZE = 7  # pt: the markers of the camera view, which the numbers keep clear of


def law_color(law: str) -> str:
    """The colour of a law in every figure; laws of one's own, grey."""
    order = law_order(law)
    return LAW_COLORS[order] if order < len(LAW_COLORS) else "#7f7f7f"


def converged_since(trajectory, settle_time: float) -> int | None:
    """Index of the first tick of the converged stretch that ends the run, if it lasts at
    least settle_time [s], else None: summary.json's rule, whose time_to_converge is that
    tick's time."""
    state, time = trajectory.state, trajectory.time
    if len(state) == 0 or state[-1] != Mode.CONVERGED:
        return None
    since = _final_stretch(state == Mode.CONVERGED)
    return since if time[-1] - time[since] >= settle_time - 1e-9 else None


def shown_states(trajectory, settle_time: float) -> np.ndarray:
    """The state at each tick as the figures draw it: CONVERGED only over the converged
    stretch that summary.json counts (converged_since); a tick below the stop threshold
    before it, or in a final stretch shorter than settle_time [s], as the law it
    commanded (the state of the tick before)."""
    state = np.asarray(trajectory.state)
    converged = state == Mode.CONVERGED
    law = state[np.maximum.accumulate(np.where(converged, 0, np.arange(len(state))))]
    shown = np.where(converged, law, state)
    since = converged_since(trajectory, settle_time)
    if since is not None:
        shown[since:] = Mode.CONVERGED
    return shown


def _state_runs(time: np.ndarray, state: np.ndarray) -> dict:
    """{mode: [(start [s], width [s])]}: each run of equal state, at least SEEN_WIDTH of
    the run's span wide, so that a state held for one tick is seen."""
    if len(time) == 0:
        return {}
    period = time[1] - time[0] if len(time) > 1 else 1.0
    least = SEEN_WIDTH * (time[-1] + period - time[0])
    starts = np.concatenate(([0], np.nonzero(np.diff(state))[0] + 1))
    ends = np.concatenate((starts[1:], [len(state)]))
    runs = {}
    for a, b in zip(starts, ends, strict=True):
        runs.setdefault(Mode(int(state[a])), []).append((time[a], max(time[b - 1] + period - time[a], least)))
    return runs


def _state_legend(fig, state: np.ndarray) -> None:
    """A legend of the states drawn (shown_states), under the figure, in three columns
    (a 10 in wide figure holds three of the longest labels)."""
    shown = [m for m in MODE_LABELS if np.any(state == m)]
    handles = [Patch(facecolor=MODE_COLORS[m], label=MODE_LABELS[m]) for m in shown]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 3), fontsize="small")


def draw_state_strip(ax, trajectory, settle_time: float = 0.0) -> None:
    """The controller's state at each tick (shown_states) as a coloured strip over the
    time axis."""
    for mode, runs in _state_runs(trajectory.time, shown_states(trajectory, settle_time)).items():
        ax.broken_barh(runs, (0, 1), color=MODE_COLORS[mode], lw=0)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.set_ylabel("state", rotation=0, ha="right", va="center")


def draw_velocities(axes, trajectory, settle_time: float = 0.0) -> None:
    """The commanded twist's six components over time, camera frame C (Figs. 2-3 (b), (c)):
    v_x, v_y, v_z [m/s] on the second-last axes and omega_x, omega_y, omega_z [rad/s] on
    the last; on a first one, if given, the state at each tick as a strip (shown_states).
    Signed, as commanded: backing off along the optical axis (S3) is v_z < 0."""
    tr = trajectory
    *strip, v_ax, omega_ax = axes
    if strip:
        draw_state_strip(strip[0], tr, settle_time)
        strip[0].set_title("commanded camera twist (camera frame C), and the controller's state", fontsize="medium")
    else:
        v_ax.set_title("commanded camera twist (camera frame C)", fontsize="medium")
    for ax, twist, name, unit in ((v_ax, tr.v, "v", "m/s"), (omega_ax, tr.omega, "\\omega", "rad/s")):
        ax.axhline(0.0, color="0.4", lw=0.6)
        for k, axis in enumerate("xyz"):
            ax.plot(tr.time, twist[:, k], color=AXIS_COLORS[k], lw=0.8, label=f"${name}_{axis}$")
        ax.set_ylabel(f"${name}$ [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")  # beside the axes, off the data
    omega_ax.set_xlabel("time [s]")


def start_title(scenario) -> str:
    """The law and the start of a scenario, as the paper gives an example's: theta (the
    exponential coordinates of R_WC) [deg] and c (p_WC) [cm]; and the arm, if any."""
    start = scenario.initial_camera
    theta = ", ".join(f"{np.degrees(a):.0f}".replace("-", "−") for a in start.rotation)
    c = ", ".join(f"{100 * x:.0f}".replace("-", "−") for x in start.position)
    robot = scenario.robot
    carrier = "" if robot is None else f", on the {robot.model_instance} arm" if robot.model_instance else ", on an arm"
    return f"{scenario.controller.law} law from θ = [{theta}]°, c = [{c}] cm{carrier}"


def draw_camera_view(ax, trajectory, scenario, title=None, legend=True) -> None:
    """Each point's image trajectory, with arrowheads along it, its initial (o) and desired
    (x) places numbered, and where it left the image or, in a run that did not converge,
    where it ended; over the shaded bands A2 and A1 (Figs. 2-3 (d)), or for a CBF law its
    margin. The title names the law, the start and the outcome, unless one is given."""
    tr, bands, barrier = trajectory, image_bands(scenario), servo_spec(scenario).barrier
    if barrier is not None:
        _margin(ax, bands, barrier.margin)
    else:
        _shaded_bands(ax, bands)
    desired = desired_view(scenario)
    outside = (tr.depth <= 0) | (bands.distances(tr.image_points.reshape(-1, 2)).reshape(tr.depth.shape) < 0)
    settled = converged_since(tr, scenario.controller.settle_time) is not None
    lost_label, end_label = "left the image", "where it ended (not converged)"
    numbers, markers = [], [tr.image_points[0], desired]
    for i in range(tr.image_points.shape[1]):
        left = np.nonzero(outside[:, i])[0]
        end = left[0] + 1 if len(left) else len(tr.time)  # the trace up to where the point left
        colour = f"C{i % 10}"  # one colour per point: its trace, its initial and desired places, its number
        trace = tr.image_points[:end, i]
        ax.plot(*trace.T, lw=1, color=colour)
        _arrowheads(ax, trace, colour)
        ax.plot(*tr.image_points[0, i], "o", mfc="white", mec=colour, mew=1.5, ms=MARKER_SIZE - 1, zorder=3)
        ax.plot(*desired[i], "x", color=colour, mew=2, ms=MARKER_SIZE, zorder=3)
        numbers += [(tr.image_points[0, i], str(i), colour), (desired[i], str(i), colour)]
        if len(left):
            u, v = np.clip(tr.image_points[left[0], i], 0, (bands.width, bands.height))
            ax.plot(u, v, "s", ms=MARKER_SIZE, mfc="none", mec="k", mew=1.5, label=lost_label, zorder=3)
            lost_label = None
            markers.append([(u, v)])
        elif not settled:
            ax.plot(*trace[-1], "o", ms=MARKER_SIZE - 1, mfc=colour, mec="k", mew=1, label=end_label, zorder=3)
            end_label = None
            markers.append(trace[-1:])
    ax.plot([], [], "o", mfc="white", mec="k", label="initial (numbered)")
    ax.plot([], [], "x", color="k", mew=2, label="desired (numbered)")
    if title is None:
        since = converged_since(tr, scenario.controller.settle_time)
        duration = tr.time[-1] + (tr.time[1] - tr.time[0] if len(tr.time) > 1 else 0.0)
        outcome = f"converged at {tr.time[since]:.1f} s" if since is not None else f"not converged in {duration:.0f} s"
        regions = "the CBF margin" if barrier is not None else "the bands A2 and A1"
        title = f"{start_title(scenario)}\nthe points' image trajectories, with {regions}: {outcome}"
    ax.set_title(title, fontsize="medium")
    ax.set_xlim(-0.05 * bands.width, 1.05 * bands.width)
    ax.set_ylim(1.05 * bands.height, -0.05 * bands.height)  # image v axis points down
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize="small", frameon=False)
    _place_numbers(ax, numbers, np.vstack(markers))


def _arrowheads(ax, trace: np.ndarray, colour: str) -> None:
    """Arrowheads at ARROWS along an image trajectory (n, 2) [px], pointing the way it went."""
    along = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(trace, axis=0), axis=1))))
    if along[-1] < 10.0:  # px: too short to show a way
        return
    for fraction in ARROWS:
        a = np.searchsorted(along, fraction * along[-1])
        b = min(np.searchsorted(along, along[a] + 2.0), len(trace) - 1)  # 2 px on: the local way
        head = FancyArrowPatch(trace[a], trace[b], arrowstyle="-|>", mutation_scale=12, color=colour, lw=0, zorder=2.5)
        ax.add_patch(head)


def _place_numbers(ax, numbers, markers: np.ndarray) -> None:
    """Each (anchor [px], text, colour) of numbers written beside its anchor at the first
    of LABEL_PLACES where it overlaps no number placed before it and no marker (markers
    (m, 2) [px]), or else where it overlaps fewest, on the figure as laid out."""
    fig = ax.figure
    fig.draw_without_rendering()  # the layout, so that the overlaps tested are the ones drawn
    half = 0.5 * MARKER_SIZE * fig.dpi / 72.0
    taken = [Bbox.from_extents(x - half, y - half, x + half, y + half) for x, y in ax.transData.transform(markers)]
    halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]
    inside = ax.get_window_extent()
    for where, text, colour in numbers:
        best = None
        for dx, dy, ha, va in LABEL_PLACES:
            label = ax.annotate(text, where, xytext=(dx, dy), textcoords="offset points", ha=ha, va=va, fontsize=9,
                                weight="bold", color=colour, path_effects=halo, zorder=4)  # fmt: skip
            box = label.get_window_extent()
            overlaps = sum(box.overlaps(other) for other in taken) + (not inside.contains(*box.min))
            overlaps += not inside.contains(*box.max)
            if best is None or overlaps < best[0]:
                if best is not None:
                    best[1].remove()
                best = (overlaps, label, box)
            else:
                label.remove()
            if overlaps == 0:
                break
        taken.append(best[2])


def law_comparison_grid(count: int) -> tuple[int, int]:
    """(rows, columns) of the panels of draw_law_comparison for `count` laws: two
    columns (one for a single law), as many rows as they need."""
    columns = min(count, 2)
    return -(-count // columns), columns


def law_comparison_figure(runs) -> Figure:
    """draw_law_comparison on a figure of its own: panels 5.5 in wide at the image's
    aspect, with room for each one's title and axis labels, and the legend."""
    rows, columns = law_comparison_grid(len(runs))
    camera = runs[0][0].camera
    height = rows * (5.5 * camera.height / camera.width + 0.7) + 0.9
    fig = Figure(figsize=(5.5 * columns, height), layout="constrained")
    draw_law_comparison(fig, runs)
    return fig


def draw_law_comparison(fig, runs) -> None:
    """The image trajectories of several laws from the same start, one panel each: runs is
    a list of (scenario, trajectory, summary) (summary.summarize), one per law."""
    axes = np.atleast_1d(fig.subplots(*law_comparison_grid(len(runs)))).ravel()
    for ax in axes[len(runs) :]:
        ax.set_visible(False)
    fig.suptitle("the true image trajectories of every law from the same start", fontsize="medium")
    for ax, (scenario, trajectory, summary) in zip(axes, runs, strict=False):
        kept = "every point kept" if summary["fov_kept"] else "a point lost"
        converged = f"converged at {summary['time_to_converge']:.0f} s" if summary["converged"] else "not converged"
        title = f"{summary['law']}: {kept}, {converged}"
        draw_camera_view(ax, trajectory, scenario, title=title, legend=False)
        ax.title.set_color(law_color(summary["law"]))
    handles = {}
    for ax in axes[: len(runs)]:  # each label once, from the panels that have it
        handles |= {label: h for h, label in zip(*ax.get_legend_handles_labels(), strict=True) if label not in handles}
    fig.legend(
        handles.values(), handles.keys(), loc="outside lower center", ncol=min(len(handles), 4), fontsize="small"
    )


def draw_path_3d(ax, trajectory, scenario) -> None:
    """On 3-D axes, to scale: the camera-centre path with the target points and both
    camera frames (Figs. 2-3 (a), (e)). On an arm, with the arm at its start and at its
    end, in the frame B of the arm's base (ArmRecord.base_position, base_rotation: +z up,
    against gravity), the base marked; else in the desired camera frame W."""
    tr = trajectory
    if tr.arm is not None:
        R_BW = tr.arm.base_rotation.T
        p_BW = -R_BW @ tr.arm.base_position
        where = "the frame B of the arm's base"
    else:
        R_BW, p_BW, where = np.eye(3), np.zeros(3), "the desired camera frame W"
    p = tr.camera_position @ R_BW.T + p_BW
    ax.plot(*p.T, color="k", lw=1.2, label="camera centre")
    points = target_points(scenario) @ R_BW.T + p_BW
    ax.scatter(*points.T, color="C3", edgecolor="k", linewidth=0.5, s=30, depthshade=False, label="target points")
    arm = tr.arm.link_positions @ R_BW.T + p_BW if tr.arm is not None else np.zeros((0, 0, 3))
    for links, shade, label in zip(arm, ("0.65", "0.25"), ("the arm at the start", "the arm at the end"), strict=False):
        ax.plot(*links.T, "o-", color=shade, lw=3, ms=4, alpha=0.8, label=label)
    if tr.arm is not None:
        ax.scatter(0, 0, 0, marker="s", s=70, color="k", depthshade=False, label="the arm's base (origin of B)")
    scale = 0.15 * max(np.ptp(np.vstack((p, points)), axis=0).max(), 1e-3)
    halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]
    beside = offset_copy(ax.transData, fig=ax.figure, x=5, y=-5, units="points")
    tips = []
    for R, origin, label in ((R_BW @ tr.camera_rotation[0], p[0], "initial"), (R_BW, p_BW, "desired")):
        for axis, color in enumerate(AXIS_COLORS):
            ax.quiver(*origin, *(scale * R[:, axis]), color=color, lw=1.5)
            tips.append(origin + scale * R[:, axis])
        ax.text(*origin, label, transform=beside, ha="left", va="top", fontsize="small", path_effects=halo)
    # To scale: equal spans on every axis, about the middle of all that is drawn.
    drawn = np.vstack((p, points, tips, arm.reshape(-1, 3), np.zeros((1, 3)) if tr.arm is not None else p[:1]))
    middle = 0.5 * (drawn.min(axis=0) + drawn.max(axis=0))
    half = 0.55 * max(np.ptp(drawn, axis=0).max(), 1e-3)
    ax.set_xlim(middle[0] - half, middle[0] + half)
    ax.set_ylim(middle[1] - half, middle[1] + half)
    ax.set_zlim(middle[2] - half, middle[2] + half)
    ax.set_aspect("equal")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    names = ("x", "y", "z (optical axis)")
    arrows = [Line2D([], [], color=c, lw=1.5, label=f"camera {a}") for c, a in zip(AXIS_COLORS, names, strict=True)]
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + arrows, loc="upper center", bbox_to_anchor=(0.5, -0.04), ncol=3, fontsize="small")
    ax.set_title(f"camera-centre path in {where}", fontsize="medium")


def draw_errors(axes, trajectory, label=None, scenario=None) -> None:
    """The true position [mm] and rotation [deg] errors of the camera over time (the
    simulator's pose, not the controller's estimate) and, on a third axes if given, the
    image error the controller measured, epsilon of eq. (2) [normalised units], each on a
    logarithmic scale with readable ticks. A label names the run in a legend, for runs
    compared on the same axes; else, with a scenario, its stop threshold is drawn on
    epsilon and the moments that explain the errors' course are marked (_milestones)."""
    tr = trajectory
    panels = (
        (1e3 * np.linalg.norm(tr.camera_position, axis=1), "position error [mm]", "true camera position error"),
        (np.degrees(rotation_angles(tr.camera_rotation)), "rotation error [deg]", "true camera rotation error"),
        (tr.image_error, "ε [normalised units]", "measured image error ε, eq. (2)"),
    )
    for ax, (values, ylabel, title) in zip(axes, panels, strict=False):
        values = np.maximum(values, 1e-9)
        ax.semilogy(tr.time, values, lw=1, label=label)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize="medium")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        ax.grid(alpha=0.12, which="minor")
        _readable_log_ticks(ax, values)
    if label is not None:
        axes[0].legend(fontsize="small")
        return
    if scenario is None:
        return
    if len(axes) > 2:
        threshold = servo_spec(scenario).stop_threshold
        axes[2].axhline(threshold, color="k", ls=(0, (4, 2)), lw=1, label=f"stop threshold ({threshold:.3g})")
    for time, style, what in _milestones(tr, scenario.controller.settle_time):
        for ax in axes:
            ax.axvline(time, color=style[0], ls=style[1], lw=1, label=f"{what} from {time:.1f} s")
    if axes[-1].get_legend_handles_labels()[0]:
        axes[-1].legend(fontsize="small", loc="best")


def _readable_log_ticks(ax, values: np.ndarray) -> None:
    """Labelled major ticks on a logarithmic y axis that read on any span of values:
    decades where at least three fall on it, else 1-2-5, else every digit; as plain
    numbers (0.001 to 10000), beyond them as powers of ten."""
    low, high = float(values.min()), float(values.max())
    for subs in ((1.0,), (1.0, 2.0, 5.0), tuple(range(1, 10))):
        ticks = LogLocator(subs=subs, numticks=30).tick_values(low, high)
        if np.count_nonzero((ticks >= low) & (ticks <= high)) >= 3:
            break
    ax.yaxis.set_major_locator(LogLocator(subs=subs, numticks=30))
    ax.yaxis.set_major_formatter(FuncFormatter(_tick_label))
    ax.yaxis.set_minor_locator(LogLocator(subs=tuple(range(2, 10)), numticks=30))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _tick_label(value: float, _position=None) -> str:
    """A logarithmic axis' tick: a plain number from 0.001 to 10000, else a power of ten."""
    if 1e-3 <= value < 1e5:
        return f"{value:g}"
    exponent = int(np.floor(np.log10(value) + 1e-9))
    mantissa = round(value / 10.0**exponent)
    return f"$10^{{{exponent}}}$" if mantissa == 1 else f"${mantissa}\\times10^{{{exponent}}}$"


def _milestones(tr, settle_time: float) -> list:
    """(time [s], (colour, line style), what) of the moments that explain the errors'
    course: the start of the converged stretch that ends the run (converged_since: the
    summary's time to converge), of the terminal phase, and of a rotation-only estimate
    that lasts to the end (where the translation left is seen as a rotation, and turning
    to cancel it can raise the rotation error) when it starts before LATE of the run."""
    found = []
    since = converged_since(tr, settle_time)
    if since is not None:
        found.append((float(tr.time[since]), (MODE_COLORS[Mode.CONVERGED], "--"), "converged"))
    terminal = np.flatnonzero(tr.state == Mode.TERMINAL)
    if len(terminal):
        found.append((float(tr.time[terminal[0]]), (MODE_COLORS[Mode.TERMINAL], ":"), "terminal phase"))
    rotation_only = tr.estimate_status == EstimateStatus.NO_TRANSLATION
    if len(rotation_only) and rotation_only[-1]:
        start = _final_stretch(rotation_only)
        if start < LATE * len(rotation_only):
            found.append((float(tr.time[start]), ("0.35", "-."), "rotation-only estimate"))
    return found


def _final_stretch(flags: np.ndarray) -> int:
    """The first index of the stretch of True that ends the array."""
    off = np.flatnonzero(~flags)
    return int(off[-1]) + 1 if len(off) else 0


def draw_state_timeline(ax, trajectory, settle_time: float = 0.0) -> None:
    """The controller's state at each tick (shown_states), a row per state drawn, in the
    order of Table I's restrictiveness and then the others: each run of a state a bar on
    its row."""
    tr = trajectory
    runs = _state_runs(tr.time, shown_states(tr, settle_time))
    order = [m for m in MODE_LABELS if m in runs]
    for row, mode in enumerate(order):
        ax.broken_barh(runs[mode], (row - 0.35, 0.7), color=MODE_COLORS[mode], lw=0)
    ax.set_yticks(range(len(order)), [m.name for m in order])
    ax.set_ylim(-0.6, len(order) - 0.4)
    ax.set_xlim(tr.time[0] if len(tr.time) else 0, tr.time[-1] if len(tr.time) else 1)
    ax.set_xlabel("time [s]")
    ax.set_title("the controller's state at each tick", fontsize="medium")
    ax.grid(alpha=0.3, axis="x")


def _shaded_bands(ax, bands) -> None:
    """The bands A2 and A1 shaded (as docs/bands.png), A0 left white, and the image border."""
    for inset, colour, label in (
        (0.0, A2_COLOR, f"A2, the outer band ({bands.outer:g} px)"),
        (bands.outer, A1_COLOR, f"A1, the inner band ({bands.inner:g} px)"),
        (bands.a0_edge, "white", "_A0"),
    ):
        size = (bands.width - 2 * inset, bands.height - 2 * inset)
        ax.add_patch(Rectangle((inset, inset), *size, color=colour, lw=0, label=label, zorder=0))
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k", label="image border"))


def _band_edges(ax, bands) -> None:
    """The image border and the inner edges of bands A2 and A1 as lines (over an image)."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k", label="image border"))
    edges = ((bands.outer, ":", "outer band A2 ends"), (bands.a0_edge, "--", "inner band A1 ends: A0 inside"))
    for inset, style, label in edges:
        size = (bands.width - 2 * inset, bands.height - 2 * inset)
        ax.add_patch(Rectangle((inset, inset), *size, fill=False, ls=style, color="0.4", label=label))


def _margin(ax, bands, margin: float) -> None:
    """The CBF margin inside the image border shaded, and the border."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, color=MARGIN_COLOR, lw=0, zorder=0,
                           label=f"CBF margin ({margin:g} px)"))  # fmt: skip
    size = (bands.width - 2 * margin, bands.height - 2 * margin)
    ax.add_patch(Rectangle((margin, margin), *size, color="white", lw=0, zorder=0, label="_inside"))
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k", label="image border"))


def draw_camera_frames(fig, trajectory, scenario) -> None:
    """A contact sheet of the rendered camera's kept images (trajectory.camera_frames),
    each with the markers the detector finds in it, the desired points and the bands."""
    frames, bands = trajectory.camera_frames, image_bands(scenario)
    columns = min(3, len(frames))
    axes = np.atleast_1d(fig.subplots(-(-len(frames) // columns), columns)).ravel()
    desired, n = desired_view(scenario), len(target_points(scenario))
    for ax, (t, image) in zip(axes, frames, strict=False):
        ax.imshow(image, extent=(0, bands.width, bands.height, 0), interpolation="nearest")
        _band_edges(ax, bands)
        rgba = np.dstack((image, np.full(image.shape[:2], 255, np.uint8)))
        pixels, seen = split_measurement(detect_markers(rgba, n))
        ax.plot(*desired.T, "o", mfc="none", mec="lime", ms=7, mew=1.2, label="desired points")
        ax.plot(*pixels[seen].T, "+", color="k", ms=6, mew=0.8, label="detected")
        ax.set_title(f"t = {t:.1f} s: {int(seen.sum())} of {n} points seen", fontsize="medium")
        ax.set_xlim(-5, bands.width + 5)
        ax.set_ylim(bands.height + 5, -5)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes[len(frames) :]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize="small")
    fig.suptitle(f"what the rendered camera sees ({bands.width:g} x {bands.height:g} px)", fontsize="medium")


# The figures of a run, without pyplot: nothing global is kept, and pyplot's import is spared.
def velocities_figure(trajectory, scenario) -> Figure:
    """velocities.png: the state strip over the commanded v and omega, and the states' legend."""
    fig = Figure(figsize=(10, 6.4), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True, height_ratios=(0.18, 1, 1))
    draw_velocities(axes, trajectory, scenario.controller.settle_time)
    _state_legend(fig, shown_states(trajectory, scenario.controller.settle_time))
    return fig


def camera_view_figure(trajectory, scenario) -> Figure:
    """camera_view.png, 8 in wide at the image's aspect, with room for the title and legend."""
    cam = scenario.camera
    fig = Figure(figsize=(8, 8 * cam.height / cam.width + 1.4), layout="constrained")
    draw_camera_view(fig.subplots(), trajectory, scenario)
    return fig


def path_3d_figure(trajectory, scenario) -> Figure:
    """path_3d.png."""
    fig = Figure(figsize=(7, 7.4), layout="constrained")
    draw_path_3d(fig.add_subplot(projection="3d"), trajectory, scenario)
    return fig


def states_figure(trajectory, scenario) -> Figure:
    """states.png: the state timeline, a row per state drawn, and the states' legend."""
    shown = shown_states(trajectory, scenario.controller.settle_time)
    fig = Figure(figsize=(10, 1.9 + 0.3 * len(np.unique(shown))), layout="constrained")
    draw_state_timeline(fig.subplots(), trajectory, scenario.controller.settle_time)
    _state_legend(fig, shown)
    return fig


def errors_figure(trajectory, scenario) -> Figure:
    """errors.png: the true position and rotation errors and the measured image error."""
    fig = Figure(figsize=(12, 3.4), layout="constrained")
    draw_errors(fig.subplots(1, 3), trajectory, scenario=scenario)
    return fig


def camera_frames_figure(trajectory, scenario) -> Figure:
    """camera_frames.png: three images a row, at the image's aspect."""
    rows = -(-len(trajectory.camera_frames) // 3)
    cam = scenario.camera
    fig = Figure(figsize=(10, rows * 10 / 3 * cam.height / cam.width + 1.0), layout="constrained")
    draw_camera_frames(fig, trajectory, scenario)
    return fig


# What save_figures writes, and how each is drawn.
FIGURES = {
    "velocities.png": velocities_figure,
    "camera_view.png": camera_view_figure,
    "path_3d.png": path_3d_figure,
    "states.png": states_figure,
    "errors.png": errors_figure,
    "camera_frames.png": camera_frames_figure,
}
FIGURE_NAMES = tuple(FIGURES)


def save_figures(trajectory, scenario, folder: Path) -> None:
    """Writes velocities.png, camera_view.png, path_3d.png, states.png and errors.png into
    folder, and camera_frames.png for a rendered camera."""
    for name, figure in FIGURES.items():
        if name != "camera_frames.png" or trajectory.camera_frames:
            save_png(figure(trajectory, scenario), Path(folder) / name)
