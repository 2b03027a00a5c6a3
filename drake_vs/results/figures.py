"""The panels of the paper's Figs. 2 and 3, drawn from a run's trajectory."""

from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import LogLocator, MaxNLocator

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
    Mode.CONVERGED: "CONVERGED: at the goal",
    Mode.HOLD: "HOLD: too few points",
    Mode.FILTERED: "FILTERED: CBF changed the twist",
    Mode.FALLBACK: "FALLBACK: no CBF solution, law (5)",
}
# One colour per law, in every figure that tells laws apart (tab10, in registration order).
LAW_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
SEEN_WIDTH = 0.004  # a run of one state is drawn at least this fraction of the time axis wide


def law_color(law: str) -> str:
    """The colour of a law in every figure; laws of one's own, grey."""
    order = law_order(law)
    return LAW_COLORS[order] if order < len(LAW_COLORS) else "#7f7f7f"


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
    """A legend of the states that occur in the run, under the figure."""
    shown = [m for m in MODE_LABELS if np.any(state == m)]
    handles = [Patch(facecolor=MODE_COLORS[m], label=MODE_LABELS[m]) for m in shown]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 5), fontsize="small")


def draw_state_strip(ax, trajectory) -> None:
    """The controller's state at each tick as a coloured strip over the time axis."""
    for mode, runs in _state_runs(trajectory.time, trajectory.state).items():
        ax.broken_barh(runs, (0, 1), color=MODE_COLORS[mode], lw=0)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.set_ylabel("state", rotation=0, ha="right", va="center")


def draw_velocities(axes, trajectory) -> None:
    """The commanded |v| and |omega| over time (Figs. 2-3 (b), (c)) on the last two axes,
    and on a first one, if given, the state at each tick as a strip. A law that commands
    no rotation (S2T, S3) or no translation (S2R) draws the speed down to zero there."""
    tr = trajectory
    *strip, v_ax, omega_ax = axes
    if strip:
        draw_state_strip(strip[0], tr)
        strip[0].set_title("commanded camera speeds, and the controller's state", fontsize="medium")
    else:
        v_ax.set_title("commanded camera speeds", fontsize="medium")
    for ax, values, label in (
        (v_ax, np.linalg.norm(tr.v, axis=1), "|v| [m/s]"),
        (omega_ax, np.linalg.norm(tr.omega, axis=1), "|ω| [rad/s]"),
    ):
        ax.plot(tr.time, values, color="k", lw=0.7)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    omega_ax.set_xlabel("time [s]")


def draw_camera_view(ax, trajectory, scenario, title=None, legend=True) -> None:
    """Each point's image trajectory, with the border and both bands (Figs. 2-3 (d)), or
    for a CBF law its margin."""
    tr, bands, barrier = trajectory, image_bands(scenario), servo_spec(scenario).barrier
    if barrier is not None:
        _margin(ax, bands, barrier.margin)
    else:
        _band_edges(ax, bands)
    desired = desired_view(scenario)
    outside = (tr.depth <= 0) | (bands.distances(tr.image_points.reshape(-1, 2)).reshape(tr.depth.shape) < 0)
    lost_label = "left the image"
    halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]
    for i in range(tr.image_points.shape[1]):
        left = np.nonzero(outside[:, i])[0]
        end = left[0] + 1 if len(left) else len(tr.time)  # the trace up to where the point left
        colour = f"C{i % 10}"  # one colour per point: its trace, its initial and desired places, its number
        ax.plot(tr.image_points[:end, i, 0], tr.image_points[:end, i, 1], lw=1, color=colour)
        ax.plot(*tr.image_points[0, i], "o", mfc="white", mec=colour, mew=1.5, ms=6, zorder=3)
        ax.plot(*desired[i], "x", color=colour, mew=2, ms=7, zorder=3)
        for where, offset in ((tr.image_points[0, i], (5, 4)), (desired[i], (5, -10))):
            ax.annotate(str(i), where, xytext=offset, textcoords="offset points", fontsize=9, weight="bold",
                        color=colour, path_effects=halo, zorder=4)  # fmt: skip
        if len(left):
            u, v = np.clip(tr.image_points[left[0], i], 0, (bands.width, bands.height))
            ax.plot(u, v, "s", ms=7, mfc="none", mec="k", mew=1.5, label=lost_label, zorder=3)
            lost_label = None
    ax.plot([], [], "o", mfc="white", mec="k", label="initial (numbered)")
    ax.plot([], [], "x", color="k", mew=2, label="desired (numbered)")
    regions = "the CBF margin" if barrier is not None else "the bands A2 and A1"
    ax.set_title(title or f"image trajectories of the points, with {regions}", fontsize="medium")
    ax.set_xlim(-0.05 * bands.width, 1.05 * bands.width)
    ax.set_ylim(1.05 * bands.height, -0.05 * bands.height)  # image v axis points down
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize="small", frameon=False)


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
    for ax, (scenario, trajectory, summary) in zip(axes, runs, strict=False):
        kept = "every point kept" if summary["fov_kept"] else "a point lost"
        converged = f"converged at {summary['time_to_converge']:.0f} s" if summary["converged"] else "not converged"
        title = f"{summary['law']}: {kept}, {converged}"
        draw_camera_view(ax, trajectory, scenario, title=title, legend=False)
        ax.title.set_color(law_color(summary["law"]))
    for ax in axes[len(runs) :]:
        ax.set_visible(False)
    handles = {}
    for ax in axes[: len(runs)]:  # each label once, from the panels that have it
        handles |= {label: h for h, label in zip(*ax.get_legend_handles_labels(), strict=True) if label not in handles}
    fig.legend(
        handles.values(), handles.keys(), loc="outside lower center", ncol=min(len(handles), 4), fontsize="small"
    )
    fig.suptitle("the true image trajectories of every law from the same start", fontsize="medium")


def draw_path_3d(ax, trajectory, scenario) -> None:
    """On 3-D axes: the camera-centre path with the target points and both camera frames
    (Figs. 2-3 (a), (e))."""
    tr = trajectory
    p = tr.camera_position
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", lw=1.2, label="camera centre")
    points = target_points(scenario)
    ax.scatter(*points.T, color="C3", edgecolor="k", linewidth=0.5, s=30, depthshade=False, label="target points")
    arm = tr.arm.link_positions if tr.arm is not None else np.zeros((0, 0, 3))
    for links, shade, label in zip(arm, ("0.65", "0.25"), ("the arm at the start", "the arm at the end"), strict=False):
        ax.plot(*links.T, "o-", color=shade, lw=3, ms=4, alpha=0.8, label=label)
    scale = 0.15 * max(np.ptp(np.vstack((p, points)), axis=0).max(), 1e-3)
    for R, origin, label in ((tr.camera_rotation[0], p[0], "initial"), (np.eye(3), np.zeros(3), "desired")):
        for axis, color in zip(range(3), ("r", "g", "b"), strict=True):
            d = scale * R[:, axis]
            ax.quiver(*origin, *d, color=color, lw=1.5)
        # the label beside the frame, away from its arrows: opposite their mean direction
        where = origin - 1.1 * scale * R.sum(axis=1) / np.sqrt(3)
        ax.text(
            *where, label, ha="center", va="center", fontsize="small", bbox={"fc": "white", "ec": "none", "alpha": 0.8}
        )
    # True proportions, except that no axis is drawn shorter than 0.7 of the longest
    # (where the box would be a narrow tower, its ticks and label run together).
    extent = np.maximum(np.ptp(np.vstack((p, points, np.zeros((1, 3)), *arm)), axis=0), 1e-3)
    ax.set_box_aspect(np.maximum(extent, 0.7 * extent.max()))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    axes_names = ("x", "y", "z (optical axis)")
    arrows = [Line2D([], [], color=c, lw=1.5, label=f"camera {a}") for c, a in zip("rgb", axes_names, strict=True)]
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + arrows, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize="small")
    ax.set_title("camera-centre path in the desired camera frame W", fontsize="medium")


def draw_errors(axes, trajectory, label=None) -> None:
    """The true position [mm] and rotation [deg] errors of the camera over time, on two
    axes with logarithmic scales (the simulator's pose, not the controller's estimate)."""
    tr = trajectory
    position = 1e3 * np.linalg.norm(tr.camera_position, axis=1)
    rotation = np.degrees(rotation_angles(tr.camera_rotation))
    for ax, values, ylabel in ((axes[0], position, "position error [mm]"), (axes[1], rotation, "rotation error [deg]")):
        ax.semilogy(tr.time, np.maximum(values, 1e-6), lw=1, label=label)
        ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # 1-2-5 gridlines: readable, and quick to lay out
        ax.set_ylabel(ylabel)
        ax.set_title(f"true camera {ylabel.split()[0]} error", fontsize="medium")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3, which="both")
    if label is not None:
        axes[0].legend(fontsize="small")
        return
    for time, style, what in _milestones(tr):
        for ax in axes:
            ax.axvline(time, color=style[0], ls=style[1], lw=1, label=f"{what} from {time:.1f} s")
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize="small", loc="upper right")


def _milestones(tr) -> list:
    """(time [s], (colour, line style), what) of the moments that explain the errors'
    course: the start of the final converged stretch, of the terminal phase, and of a
    rotation-only estimate that lasts to the end (where the translation left is seen as
    a rotation, and turning to cancel it can raise the rotation error)."""
    found = []
    for state, style, what in ((Mode.CONVERGED, (MODE_COLORS[Mode.CONVERGED], "--"), "converged"),):
        if len(tr.state) and tr.state[-1] == state:
            found.append((float(tr.time[_final_stretch(tr.state == state)]), style, what))
    terminal = np.flatnonzero(tr.state == Mode.TERMINAL)
    if len(terminal):
        found.append((float(tr.time[terminal[0]]), (MODE_COLORS[Mode.TERMINAL], ":"), "terminal phase"))
    rotation_only = tr.estimate_status == EstimateStatus.NO_TRANSLATION
    if len(rotation_only) and rotation_only[-1]:
        found.append((float(tr.time[_final_stretch(rotation_only)]), ("0.35", "-."), "rotation-only estimate"))
    return found


def _final_stretch(flags: np.ndarray) -> int:
    """The first index of the stretch of True that ends the array."""
    off = np.flatnonzero(~flags)
    return int(off[-1]) + 1 if len(off) else 0


def draw_state_timeline(ax, trajectory) -> None:
    """The controller's state at each tick, a row per state that occurs, in the order of
    Table I's restrictiveness and then the others: each run of a state a bar on its row."""
    tr = trajectory
    runs = _state_runs(tr.time, tr.state)
    order = [m for m in MODE_LABELS if m in runs]
    for row, mode in enumerate(order):
        ax.broken_barh(runs[mode], (row - 0.35, 0.7), color=MODE_COLORS[mode], lw=0)
    ax.set_yticks(range(len(order)), [m.name for m in order])
    ax.set_ylim(-0.6, len(order) - 0.4)
    ax.set_xlim(tr.time[0] if len(tr.time) else 0, tr.time[-1] if len(tr.time) else 1)
    ax.set_xlabel("time [s]")
    ax.set_title("the controller's state at each tick", fontsize="medium")
    ax.grid(alpha=0.3, axis="x")


def _band_edges(ax, bands) -> None:
    """The image border and the inner edges of bands A2 and A1, labelled."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k", label="image border"))
    edges = ((bands.outer, ":", "outer band A2 ends"), (bands.a0_edge, "--", "inner band A1 ends: A0 inside"))
    for inset, style, label in edges:
        size = (bands.width - 2 * inset, bands.height - 2 * inset)
        ax.add_patch(Rectangle((inset, inset), *size, fill=False, ls=style, color="0.4", label=label))


def _margin(ax, bands, margin: float) -> None:
    """The image border and the CBF margin inside it, labelled."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k", label="image border"))
    size = (bands.width - 2 * margin, bands.height - 2 * margin)
    ax.add_patch(
        Rectangle((margin, margin), *size, fill=False, ls=":", color="tab:orange", label=f"CBF margin ({margin:g} px)")
    )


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


# What save_figures writes.
FIGURE_NAMES = ("velocities.png", "camera_view.png", "path_3d.png", "states.png", "errors.png", "camera_frames.png")


def save_figures(trajectory, scenario, folder: Path) -> None:
    """Writes velocities.png, camera_view.png, path_3d.png, states.png and errors.png into
    folder, and camera_frames.png for a rendered camera."""
    folder = Path(folder)
    # Figures without pyplot: nothing global is kept, and pyplot's import is spared.
    fig = Figure(figsize=(10, 5.6), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True, height_ratios=(0.18, 1, 1))
    draw_velocities(axes, trajectory)
    _state_legend(fig, trajectory.state)
    save_png(fig, folder / "velocities.png")
    cam = scenario.camera
    fig = Figure(figsize=(8, 8 * cam.height / cam.width + 1.0), layout="constrained")
    ax = fig.subplots()
    draw_camera_view(ax, trajectory, scenario)
    save_png(fig, folder / "camera_view.png")
    fig = Figure(figsize=(7, 7), layout="constrained")
    draw_path_3d(fig.add_subplot(projection="3d"), trajectory, scenario)
    save_png(fig, folder / "path_3d.png")
    fig = Figure(figsize=(10, 1.6 + 0.3 * len(np.unique(trajectory.state))), layout="constrained")
    ax = fig.subplots()
    draw_state_timeline(ax, trajectory)
    _state_legend(fig, trajectory.state)
    save_png(fig, folder / "states.png")
    fig = Figure(figsize=(10, 3.2), layout="constrained")
    axes = fig.subplots(1, 2)
    draw_errors(axes, trajectory)
    save_png(fig, folder / "errors.png")
    if trajectory.camera_frames:
        rows = -(-len(trajectory.camera_frames) // 3)
        fig = Figure(figsize=(10, rows * 10 / 3 * cam.height / cam.width + 1.0), layout="constrained")
        draw_camera_frames(fig, trajectory, scenario)
        save_png(fig, folder / "camera_frames.png")
