"""The panels of the paper's Figs. 2 and 3, drawn from a run's trajectory."""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import LogLocator, MaxNLocator

from drake_vs.core.camera import split_measurement
from drake_vs.core.detection import detect_markers
from drake_vs.core.rotation import rotation_angles
from drake_vs.core.switching import Mode
from drake_vs.results.png import save_png
from drake_vs.scenario.spec import servo_spec

MODE_COLORS = {
    Mode.CONVERGED: "#d9f2d9",
    Mode.S1: "#eeeeee",
    Mode.S2R: "#cfe2ff",
    Mode.S2T: "#fff3c4",
    Mode.S3: "#f8c9c4",
    Mode.HOLD: "#d0d0d0",
    Mode.TERMINAL: "#e3d4f5",
    Mode.FILTERED: "#ffd8a8",
    Mode.FALLBACK: "#c9a0a0",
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


def _shade_states(ax, time: np.ndarray, state: np.ndarray) -> None:
    """Shades each run of equal state over the time axis: one artist per state."""
    if len(time) == 0:
        return
    period = time[1] - time[0] if len(time) > 1 else 1.0
    starts = np.concatenate(([0], np.nonzero(np.diff(state))[0] + 1))
    ends = np.concatenate((starts[1:], [len(state)]))
    spans = [(state[a], time[a], time[b - 1] + period - time[a]) for a, b in zip(starts, ends, strict=True)]
    for mode, color in MODE_COLORS.items():
        runs = [(start, width) for m, start, width in spans if m == mode]
        if runs:
            ax.broken_barh(runs, (0, 1), transform=ax.get_xaxis_transform(), color=color, lw=0)


def _state_legend(ax, state: np.ndarray) -> None:
    """A legend of the states that occur in the run, outside the axes on the right."""
    shown = [m for m in MODE_LABELS if np.any(state == m)]
    handles = [Patch(facecolor=MODE_COLORS[m], edgecolor="0.6", label=MODE_LABELS[m]) for m in shown]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", title="state")


def draw_velocities(axes, trajectory) -> None:
    """The commanded |v| and |omega| over time on two axes, with the state of each tick
    shaded (Figs. 2-3 (b), (c)). A law that commands no rotation (S2T, S3) or no
    translation (S2R) draws the speed down to zero for that tick."""
    tr = trajectory
    for ax, values, label in (
        (axes[0], np.linalg.norm(tr.v, axis=1), "|v| [m/s]"),
        (axes[1], np.linalg.norm(tr.omega, axis=1), "|ω| [rad/s]"),
    ):
        _shade_states(ax, tr.time, tr.state)
        ax.step(tr.time, values, where="post", color="k", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title("commanded camera speeds, shaded by the controller's state", fontsize="medium")
    _state_legend(axes[0], tr.state)
    axes[1].set_xlabel("time [s]")


def draw_camera_view(ax, trajectory, scenario, title=None, legend=True) -> None:
    """Each point's image trajectory, with the border and both bands (Figs. 2-3 (d)), or
    for a CBF law its margin."""
    tr, bands, barrier = trajectory, scenario.bands(), servo_spec(scenario).barrier
    if barrier is not None:
        _margin(ax, bands, barrier.margin)
    else:
        _band_edges(ax, bands)
    desired = scenario.desired_pixels()
    outside = (tr.depth <= 0) | (bands.distances(tr.image_points.reshape(-1, 2)).reshape(tr.depth.shape) < 0)
    lost_label = "left the image"
    for i in range(tr.image_points.shape[1]):
        left = np.nonzero(outside[:, i])[0]
        end = left[0] + 1 if len(left) else len(tr.time)  # the trace up to where the point left
        (line,) = ax.plot(tr.image_points[:end, i, 0], tr.image_points[:end, i, 1], lw=1)
        ax.annotate(
            str(i),
            desired[i],
            xytext=(4, -4),
            textcoords="offset points",
            fontsize=8,
            weight="bold",
            color=line.get_color(),
        )
        if len(left):
            u, v = np.clip(tr.image_points[left[0], i], 0, (bands.width, bands.height))
            ax.plot(u, v, "s", ms=7, mfc="none", mec="k", mew=1.5, label=lost_label)
            lost_label = None
    ax.plot(tr.image_points[0, :, 0], tr.image_points[0, :, 1], "o", mfc="none", color="C0", label="initial")
    ax.plot(desired[:, 0], desired[:, 1], "x", color="r", label="desired (numbered from 0)")
    regions = "the CBF margin" if barrier is not None else "the bands A2 and A1"
    ax.set_title(title or f"image trajectories of the points, with {regions}", fontsize="medium")
    ax.set_xlim(-0.05 * bands.width, 1.05 * bands.width)
    ax.set_ylim(1.05 * bands.height, -0.05 * bands.height)  # image v axis points down
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    if legend:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=5, fontsize="small", frameon=False)


def law_comparison_grid(count: int) -> tuple[int, int]:
    """(rows, columns) of the panels of draw_law_comparison for `count` laws."""
    columns = 4 if count > 6 else (3 if count > 4 else 2)
    return -(-count // columns), columns


def law_comparison_figure(runs) -> Figure:
    """draw_law_comparison on a figure of its own: panels 4 in wide at the image's aspect,
    with room for each one's title and axis labels, and the legend."""
    rows, columns = law_comparison_grid(len(runs))
    camera = runs[0][0].camera
    fig = Figure(figsize=(4 * columns, rows * (4 * camera.height / camera.width + 0.6) + 0.7), layout="constrained")
    draw_law_comparison(fig, runs)
    return fig


def draw_law_comparison(fig, runs) -> None:
    """The image trajectories of several laws from the same start, one panel each: runs is
    a list of (scenario, trajectory, summary) (summary.summarize), one per law."""
    axes = np.atleast_1d(fig.subplots(*law_comparison_grid(len(runs)))).ravel()
    for ax, (scenario, trajectory, summary) in zip(axes, runs, strict=False):
        kept = "every point kept" if summary["fov_kept"] else "a point lost"
        converged = f"converged at {summary['time_to_converge']:.0f} s" if summary["converged"] else "not converged"
        draw_camera_view(ax, trajectory, scenario, title=f"{summary['law']}: {kept}, {converged}", legend=False)
    for ax in axes[len(runs) :]:
        ax.set_visible(False)
    handles = {}
    for ax in axes[: len(runs)]:  # each label once, from the panels that have it
        handles |= {label: h for h, label in zip(*ax.get_legend_handles_labels(), strict=True) if label not in handles}
    fig.legend(handles.values(), handles.keys(), loc="outside lower center", ncol=len(handles), fontsize="small")
    fig.suptitle("the true image trajectories of every law from the same start", fontsize="medium")


def draw_path_3d(ax, trajectory, scenario) -> None:
    """On 3-D axes: the camera-centre path with the target points and both camera frames
    (Figs. 2-3 (a), (e))."""
    tr = trajectory
    p = tr.camera_position
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", lw=1.2, label="camera centre")
    points = scenario.points()
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], color="C3", s=15, label="target points")
    scale = 0.15 * max(np.ptp(np.vstack((p, points)), axis=0).max(), 1e-3)
    for R, origin, label in ((tr.camera_rotation[0], p[0], "initial"), (np.eye(3), np.zeros(3), "desired")):
        for axis, color in zip(range(3), ("r", "g", "b"), strict=True):
            d = scale * R[:, axis]
            ax.quiver(*origin, *d, color=color, lw=1.5)
        # the label beside the frame, away from its arrows: opposite their mean direction
        ax.text(*(origin - 0.6 * scale * R.sum(axis=1) / np.sqrt(3)), label, ha="center", fontsize="small")
    # True proportions, except that no axis is drawn shorter than half the longest
    # (where its ticks and label would run together).
    extent = np.maximum(np.ptp(np.vstack((p, points, np.zeros((1, 3)))), axis=0), 1e-3)
    ax.set_box_aspect(np.maximum(extent, 0.5 * extent.max()))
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


def draw_state_timeline(ax, trajectory) -> None:
    """The controller's state at every tick, in the order of Table I's restrictiveness
    (the states that occur, and S1 to S3)."""
    tr = trajectory
    table_i = (Mode.S1, Mode.S2R, Mode.S2T, Mode.S3)
    order = [m for m in MODE_LABELS if m in table_i or np.any(tr.state == m)]  # Table I, then the others
    level = np.array([order.index(Mode(int(m))) for m in tr.state])
    _shade_states(ax, tr.time, tr.state)
    ax.step(tr.time, level, where="post", color="k", lw=0.8)
    ax.set_yticks(range(len(order)), [m.name for m in order])
    ax.set_ylim(-0.5, len(order) - 0.5)
    ax.set_xlabel("time [s]")
    ax.set_title("the controller's state at each tick", fontsize="medium")
    ax.grid(alpha=0.3)
    _state_legend(ax, tr.state)


def _band_edges(ax, bands) -> None:
    """The image border and the inner edges of bands A2 and A1, labelled."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k"))
    for inset, style, label in ((bands.outer, ":", "A2 | A1"), (bands.a0_edge, "--", "A1 | A0")):
        size = (bands.width - 2 * inset, bands.height - 2 * inset)
        ax.add_patch(Rectangle((inset, inset), *size, fill=False, ls=style, color="0.4", label=label))


def _margin(ax, bands, margin: float) -> None:
    """The image border and the CBF margin inside it, labelled."""
    ax.add_patch(Rectangle((0, 0), bands.width, bands.height, fill=False, lw=1.5, color="k"))
    size = (bands.width - 2 * margin, bands.height - 2 * margin)
    ax.add_patch(
        Rectangle((margin, margin), *size, fill=False, ls=":", color="tab:orange", label=f"CBF margin ({margin:g} px)")
    )


def draw_camera_frames(fig, trajectory, scenario) -> None:
    """A contact sheet of the rendered camera's kept images (trajectory.camera_frames),
    each with the markers the detector finds in it, the desired points and the bands."""
    frames, bands = trajectory.camera_frames, scenario.bands()
    columns = min(3, len(frames))
    axes = np.atleast_1d(fig.subplots(-(-len(frames) // columns), columns)).ravel()
    desired, n = scenario.desired_pixels(), len(scenario.points())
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
    fig = Figure(figsize=(10, 5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    draw_velocities(axes, trajectory)
    save_png(fig, folder / "velocities.png")
    cam = scenario.camera
    fig = Figure(figsize=(8, 8 * cam.height / cam.width + 1.0), layout="constrained")
    ax = fig.subplots()
    draw_camera_view(ax, trajectory, scenario)
    save_png(fig, folder / "camera_view.png")
    fig = Figure(figsize=(7, 7), layout="constrained")
    draw_path_3d(fig.add_subplot(projection="3d"), trajectory, scenario)
    save_png(fig, folder / "path_3d.png")
    fig = Figure(figsize=(10, 3.0), layout="constrained")
    ax = fig.subplots()
    draw_state_timeline(ax, trajectory)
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
