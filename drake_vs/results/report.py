"""The report of a sweep, from the results table alone: one table of every law and swept
value, where each law wins, and figures."""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_vs.core.laws import find_law, law_order
from drake_vs.core.switching import Mode
from drake_vs.results.figures import law_color
from drake_vs.results.png import save_png
from drake_vs.results.table import DIMENSIONS, read_table
from drake_vs.results.trajectory import STOP_REASONS, CarrierStatus
from drake_vs.results.writing import write_file_atomically


def _truth(rows, name):
    return np.array([row[name] == "True" for row in rows])


def _numbers(rows, name):
    return np.array([float(row[name]) if row[name] not in ("", "None") else np.nan for row in rows])


def law_statistics(rows: list[dict]) -> dict:
    """Success (converged with every point kept), FOV-kept and convergence figures of some
    rows; the switches, the ticks a CBF filter acted (FILTERED or FALLBACK) and the wall
    time per control tick of the whole trial (simulator included)."""
    success = _truth(rows, "converged") & _truth(rows, "fov_kept")
    times = _numbers(rows, "time_to_converge")[success]
    ticks = sum(_numbers(rows, f"ticks_{mode.name}") for mode in Mode)
    cbf_acted = _numbers(rows, "ticks_FILTERED") + _numbers(rows, "ticks_FALLBACK")
    return {
        "trials": len(rows),
        "success": success.mean(),
        "fov_kept": _truth(rows, "fov_kept").mean(),
        "t50": np.percentile(times, 50) if len(times) else np.nan,
        "t90": np.percentile(times, 90) if len(times) else np.nan,
        "path_ratio": np.median(_numbers(rows, "path_ratio")[success]) if success.any() else np.nan,
        "position_error": np.median(_numbers(rows, "final_position_error")[success]) if success.any() else np.nan,
        "rotation_error": np.median(_numbers(rows, "final_rotation_error")[success]) if success.any() else np.nan,
        "switches": np.median(_numbers(rows, "switches")),
        "cbf_acted": np.median(cbf_acted) if find_law(rows[0]["law"]).filters else np.nan,
        "backed_off": ((_numbers(rows, "ticks_S3") + _numbers(rows, "ticks_FALLBACK")) > 0).mean(),
        "tick_us": np.median(1e6 * _numbers(rows, "wall_time") / np.maximum(ticks, 1)),
    }


# The columns of the table on which laws are ranked: what "best" means for each (higher or
# lower), and how it is shown. Not the wall time per tick: the workers share the machine,
# and a resumed table holds rows of other runs (the benchmark measures the tick).
RANKED_COLUMNS = (
    ("success", "success", max, lambda v: f"{100 * v:.1f} %"),
    ("fov_kept", "FOV kept", max, lambda v: f"{100 * v:.1f} %"),
    ("t50", "median time to converge", min, lambda v: f"{v:.1f} s"),
    ("path_ratio", "path / straight line", min, lambda v: f"{v:.2f}"),
    ("position_error", "final position error", min, lambda v: f"{1e3 * v:.2f} mm"),
)


def shown_dimensions(rows: list[dict]) -> tuple[str, ...]:
    """The dimensions a table shows: the first three always (the sweeps' first columns),
    the others where a row has a value other than 0."""
    return tuple(d for i, d in enumerate(DIMENSIONS) if i < 3 or any(row[d] not in ("", "0", "0.0") for row in rows))


def leaders(rows: list[dict]) -> str:
    """For each combination of swept values, the law (or laws, when equal as shown) that is
    best on each of RANKED_COLUMNS: where each law wins."""
    lines = []
    dimensions = shown_dimensions(rows)
    for values, by_law in _groups(rows, dimensions).items():
        stats = {law: law_statistics(group) for law, group in by_law.items()}
        where = ", ".join(f"{d} {v}" for d, v in zip(dimensions, values, strict=True))
        lines.append(f"- {where}:")
        for name, label, best, show in RANKED_COLUMNS:
            shown = {law: show(s[name]) for law, s in stats.items() if not np.isnan(s[name])}
            if shown:
                top = show(best(stats[law][name] for law in shown))
                lines.append(f"  - {label}: {', '.join(law for law in shown if shown[law] == top)} ({top})")
    return "\n".join(lines)


def _groups(rows: list[dict], dimensions: tuple[str, ...]) -> dict:
    """Rows by the values of `dimensions` (in their numeric order), then by law (in the
    order of laws.LAWS)."""
    groups = {}
    for row in sorted(
        rows, key=lambda row: (*(_sortable(row[d]) for d in dimensions), law_order(row["law"]), row["law"])
    ):
        groups.setdefault(tuple(row[d] for d in dimensions), {}).setdefault(row["law"], []).append(row)
    return groups


def failure_reason(row: dict) -> str | None:
    """Why a trial is not a success (None: it is): the arm's stop, a point lost, or no
    convergence within the duration."""
    status = row.get("robot_status", "")
    if row["fov_kept"] != "True":
        return "a point left the image"
    if status not in ("", "ok"):
        return f"the arm stopped: {STOP_REASONS[CarrierStatus[status.upper()]]} ({status})"
    if row["converged"] != "True":
        return "did not converge within the duration"
    return None


def arm_section(rows: list[dict]) -> str:
    """For the rows on an arm: per robot and hand-eye error, every point kept, success,
    success among the starts whose previewed way the arm can follow (path_room > 0), the
    arm's final status, the peak joint speed and acceleration, and each failure with its
    reason; empty without an arm."""
    arm_rows = [row for row in rows if row.get("robot_status", "")]
    if not arm_rows:
        return ""
    lines = [
        "\n\n## The arms\n",
        "Peak joint speed and acceleration: the largest of any joint between ticks, over the trials (median "
        "and largest). Followable: the starts from which the arm can follow the servo's way to the goal, "
        "previewed at the start with an ideal camera (path_room > 0; from the others the way leaves its reach "
        "or its joint limits, or crosses a singularity), and the success among them.\n",
        "| robot | hand-eye error (deg) | law | trials | every point kept | success | followable | "
        "success, followable | arm's final status | peak joint speed (rad/s) | peak joint acceleration (rad/s²) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = {}
    for row in arm_rows:
        groups.setdefault((row["robot"], float(row["hand_eye_error"]), row["law"]), []).append(row)
    for (robot, hand_eye, law), group in sorted(groups.items()):
        statuses = {}
        for row in group:
            statuses[row["robot_status"]] = statuses.get(row["robot_status"], 0) + 1
        speed, acceleration = _numbers(group, "peak_joint_speed"), _numbers(group, "peak_joint_acceleration")
        s = law_statistics(group)
        rooms = [str(row.get("path_room", "")) for row in group]  # empty: a table from before it was measured
        followable = [row for row, room in zip(group, rooms, strict=True) if room and float(room) > 0.0]
        count = len(followable) if any(rooms) else "–"
        followed = f"{100 * law_statistics(followable)['success']:.1f} %" if followable else "–"
        lines.append(
            f"| {robot or '(base)'} | {hand_eye:g} | {law} | {len(group)} | {100 * s['fov_kept']:.1f} % | "
            f"{100 * s['success']:.1f} % | {count} | {followed} | "
            f"{', '.join(f'{k} {v}' for k, v in sorted(statuses.items()))} | "
            f"{np.nanmedian(speed):.2f} / {np.nanmax(speed):.2f} | {np.nanmedian(acceleration):.2f} / "
            f"{np.nanmax(acceleration):.2f} |"
        )
    failures = [(row, failure_reason(row)) for row in arm_rows]
    failures = [(row, reason) for row, reason in failures if reason]
    lines.append(f"\n### Failures ({len(failures)})\n")
    for row, reason in failures:
        where = f"{row['robot'] or '(base)'}, hand-eye {float(row['hand_eye_error']):g} deg, {row['law']}"
        lines.append(
            f"- trial {row['trial']} ({where}; start {float(row['start_angle_deg']):.0f} deg, "
            f"{float(row['start_distance']):.2f} m): {reason}"
        )
    return "\n".join(lines)


def _sortable(text: str) -> tuple:
    """A dimension's value as it sorts: numbers in their order, then names (robot)."""
    try:
        return (0, float(text), "")
    except ValueError:
        return (1, 0.0, text)


def _number(value: float, spec: str) -> str:
    return "–" if np.isnan(value) else format(value, spec)


def markdown_table(rows: list[dict]) -> str:
    """One line per combination of swept values and law, the laws of a combination together."""
    dimensions = shown_dimensions(rows)
    header = "| " + " | ".join(dimensions) + " | law | trials | success | FOV kept | t50 (s) | t90 (s) |"
    header += " path / straight (median) | final error (median, mm / mrad) | switches (median) |"
    header += " CBF acted (median ticks) | backed off (S3 or fallback) | µs per tick (median) |"
    lines = [header, "|" + "---|" * (header.count("|") - 1)]
    for values, by_law in _groups(rows, dimensions).items():
        for law, group in by_law.items():
            s = law_statistics(group)
            lines.append(
                "| " + " | ".join(values) + f" | {law} | {s['trials']} | {100 * s['success']:.1f} % | "
                f"{100 * s['fov_kept']:.1f} % | {_number(s['t50'], '.1f')} | {_number(s['t90'], '.1f')} | "
                f"{_number(s['path_ratio'], '.2f')} | {_number(1e3 * s['position_error'], '.2f')} / "
                f"{_number(1e3 * s['rotation_error'], '.2f')} | {s['switches']:.0f} | "
                f"{_number(s['cbf_acted'], '.0f')} | {100 * s['backed_off']:.0f} % | {s['tick_us']:.0f} |"
            )
    return "\n".join(lines)


def _laws(rows: list[dict]) -> list[str]:
    return sorted({row["law"] for row in rows}, key=lambda law: (law_order(law), law))


def _wilson(successes: np.ndarray, trials: np.ndarray, z: float = 1.96) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson score interval (95 % for z = 1.96) of a share of successes among trials."""
    middle = (successes + 0.5 * z**2) / (trials + z**2)
    half = z * np.sqrt(successes * (trials - successes) / trials + 0.25 * z**2) / (trials + z**2)
    return middle - half, middle + half


def outcomes_figure(rows: list[dict]) -> Figure:
    """outcomes.png: each law's success (converged with every point kept) against the
    start's rotation angle, over every swept value: the share in equal bins of 0 to 180
    deg (the square root of the trials per law of them, 3 to 12) with its 95 % Wilson
    interval, the laws side by side within a bin, each bin's count of trials under it."""
    laws = _laws(rows)
    per_law = max(sum(row["law"] == law for row in rows) for law in laws)
    bins = int(np.clip(round(np.sqrt(per_law)), 3, 12))
    edges = np.linspace(0.0, 180.0, bins + 1)
    width = edges[1] - edges[0]
    fig = Figure(figsize=(9, 5.2), layout="constrained")
    ax = fig.subplots()
    counts = []
    for k, law in enumerate(laws):
        group = [row for row in rows if row["law"] == law]
        success = _truth(group, "converged") & _truth(group, "fov_kept")
        which = np.clip(np.digitize(_numbers(group, "start_angle_deg"), edges) - 1, 0, bins - 1)
        trials = np.bincount(which, minlength=bins)
        won = np.bincount(which, weights=success, minlength=bins)
        counts.append(trials)
        seen = trials > 0
        share = won[seen] / trials[seen]
        low, high = _wilson(won[seen], trials[seen])
        x = edges[:-1][seen] + width * (0.5 + 0.7 * ((k + 0.5) / len(laws) - 0.5))  # the laws side by side
        ax.errorbar(
            x, 100 * share, yerr=100 * np.vstack((share - low, high - share)), fmt="o-", ms=4, lw=1.2,
            elinewidth=0.8, color=law_color(law), label=f"{law}: {int(success.sum())}/{len(group)}",
        )  # fmt: skip
    counts = np.array(counts)
    least, most = counts.min(axis=0), counts.max(axis=0)
    trials = [f"{a}" if a == b else f"{a}–{b}" for a, b in zip(least, most, strict=True)]
    ax.set_xticks(
        edges[:-1] + 0.5 * width,
        [f"{a:.0f}–{b:.0f}°\n{n}" for a, b, n in zip(edges[:-1], edges[1:], trials, strict=True)],
        fontsize="small",
    )
    ax.set_xticks(edges, minor=True)
    ax.tick_params(axis="x", which="major", length=0)
    ax.grid(axis="x", which="minor", alpha=0.4)
    ax.grid(axis="y", alpha=0.3)
    ax.set_xlim(0.0, 180.0)
    ax.set_ylim(-4, 104)
    ax.set_xlabel("initial rotation angle (bins), and the trials of a law in each bin")
    ax.set_ylabel("success [%]")
    ax.set_title(
        "each law's success (converged, every point kept) against the initial rotation: the share in each bin, "
        "with its 95 % interval",
        fontsize="small",
    )
    fig.legend(loc="outside lower center", ncol=min(len(laws), 4), fontsize="small", title="law: successes/trials",
               title_fontsize="small")  # fmt: skip
    return fig


def convergence_times_figure(rows: list[dict]) -> Figure:
    """convergence_times.png: the time to converge of each law's successful trials, their
    median, quartiles and 5th to 95th percentiles."""
    laws = _laws(rows)
    fig = Figure(figsize=(7, 1.2 + 0.45 * len(laws)), layout="constrained")
    ax = fig.subplots()
    times = []
    for law in laws:
        group = [row for row in rows if row["law"] == law]
        times.append(_numbers(group, "time_to_converge")[_truth(group, "converged") & _truth(group, "fov_kept")])
    for k, t in enumerate(times):
        if len(t):
            low, q1, median, q3, high = np.percentile(t, (5, 25, 50, 75, 95))
            ax.hlines(k, low, high, color="0.3", lw=1)  # 5th to 95th percentile
            ax.barh(k, q3 - q1, left=q1, height=0.6, color=law_color(laws[k]), alpha=0.7)  # the quartiles
            ax.vlines(median, k - 0.3, k + 0.3, color="k", lw=2)
    ax.set_yticks(range(len(laws)), [f"{law} ({len(t)})" for law, t in zip(laws, times, strict=True)])
    ax.set_ylim(len(laws) - 0.5, -0.5)
    ax.set_xlabel("time to converge [s]: median (tick), quartiles (box), 5th to 95th percentile (line)")
    ax.set_title("time to converge of each law's successful trials (their number in brackets)", fontsize="small")
    ax.grid(alpha=0.3, axis="x")
    return fig


def write_report(table: Path, out_dir: Path, command: str) -> Path:
    """Writes out_dir/report.md and out_dir/figures/{outcomes,convergence_times}.png."""
    rows = read_table(Path(table))
    figures = Path(out_dir) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    _save(outcomes_figure(rows), figures / "outcomes.png")
    _save(convergence_times_figure(rows), figures / "convergence_times.png")
    report = Path(out_dir) / "report.md"
    text = (
        "# Sweep report\n\n"
        f"`{command}`: {len(rows)} trials. Success: converged with every point kept in the image at every tick. "
        "Final errors: the true camera pose at the end of the successful trials. Switches: changes of the "
        "commanded law (for a CBF law, of the filter acting or not); CBF acted: ticks at which the safety filter "
        "changed the nominal twist or fell back; µs per tick: a trial's wall time (simulator included) over its "
        "control ticks.\n\n"
        + markdown_table(rows)
        + "\n\n## Where each law wins\n\nThe best law on each column (ties as shown). The time to converge, the "
        "path and the final error are over each law's own successful trials, which are not the same starts for "
        "every law: a law that fails the hard starts is timed on the easy ones.\n\n"
        + leaders(rows)
        + arm_section(rows)
        + "\n\n![each law's success against the initial rotation](figures/outcomes.png)\n\n"
        "![convergence times](figures/convergence_times.png)\n"
    )
    write_file_atomically(report, lambda f: f.write(text))
    return report


def _save(fig, path: Path) -> None:
    write_file_atomically(path, lambda f: save_png(fig, f, dpi=110), binary=True)
