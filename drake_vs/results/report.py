"""The report of a sweep: a table per law and figures, from the results table alone."""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from drake_vs.results.table import read_table
from drake_vs.results.writing import write_file_atomically

DIMENSIONS = ("intrinsics_error", "pixel_noise", "lost_points")


def _truth(rows, name):
    return np.array([row[name] == "True" for row in rows])


def _numbers(rows, name):
    return np.array([float(row[name]) if row[name] not in ("", "None") else np.nan for row in rows])


def law_statistics(rows: list[dict]) -> dict:
    """Success (converged with every point kept), FOV-kept and convergence figures of some rows."""
    success = _truth(rows, "converged") & _truth(rows, "fov_kept")
    times = _numbers(rows, "time_to_converge")[success]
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
        "backed_off": (_numbers(rows, "ticks_S3") > 0).mean(),
    }


def _number(value: float, spec: str) -> str:
    return "–" if np.isnan(value) else format(value, spec)


def markdown_table(rows: list[dict]) -> str:
    """One line per law and combination of swept values."""
    header = "| law | " + " | ".join(DIMENSIONS) + " | trials | success | FOV kept | t50 (s) | t90 (s) |"
    header += " path / straight (median) | final error (median, mm / mrad) | switches (median) | used S3 |"
    lines = [header, "|" + "---|" * (header.count("|") - 1)]
    groups = {}
    for row in rows:
        groups.setdefault((row["law"], *(row[d] for d in DIMENSIONS)), []).append(row)
    for (law, *values), group in sorted(groups.items(), key=lambda item: (item[0][0], *map(float, item[0][1:]))):
        s = law_statistics(group)
        lines.append(
            f"| {law} | " + " | ".join(values) + f" | {s['trials']} | {100 * s['success']:.1f} % | "
            f"{100 * s['fov_kept']:.1f} % | {_number(s['t50'], '.1f')} | {_number(s['t90'], '.1f')} | "
            f"{_number(s['path_ratio'], '.2f')} | {_number(1e3 * s['position_error'], '.2f')} / "
            f"{_number(1e3 * s['rotation_error'], '.2f')} | {s['switches']:.0f} | {100 * s['backed_off']:.0f} % |"
        )
    return "\n".join(lines)


def write_report(table: Path, out_dir: Path, command: str) -> Path:
    """Writes out_dir/report.md and out_dir/figures/{outcomes,convergence_times}.png."""
    rows = read_table(Path(table))
    laws = sorted({row["law"] for row in rows})
    figures = Path(out_dir) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 2.6 * len(laws)))
    axes = fig.subplots(len(laws), 2, squeeze=False)
    for (ax_angle, ax_distance), law in zip(axes, laws, strict=True):
        group = [row for row in rows if row["law"] == law]
        success = _truth(group, "converged") & _truth(group, "fov_kept")
        lost = ~_truth(group, "fov_kept")
        for ax, name, label in (
            (ax_angle, "start_angle_deg", "initial rotation [deg]"),
            (ax_distance, "start_distance", "initial distance [m]"),
        ):
            x = _numbers(group, name)
            y = np.random.default_rng(0).uniform(-0.3, 0.3, len(group))  # jitter, for visibility only
            ax.scatter(x[success], y[success] + 2, s=6, color="tab:green", label="converged, all kept")
            ax.scatter(
                x[~success & ~lost], y[~success & ~lost] + 1, s=6, color="tab:orange", label="kept, not converged"
            )
            ax.scatter(x[lost], y[lost], s=6, color="tab:red", label="a point lost")
            ax.set_yticks([0, 1, 2], ["a point lost", "kept, not converged", "success"])
            ax.set_ylim(-0.6, 2.6)
            ax.set_xlabel(label)
            ax.set_title(f"{law}: outcome against the {label.split(' [')[0]}", fontsize="small")
    fig.suptitle(
        "one dot per trial, in the row of its outcome (spread vertically within the row so that dots do not hide "
        "each other)",
        fontsize="small",
    )
    _save(fig, figures / "outcomes.png")
    fig = Figure(figsize=(7, 3.5))
    ax = fig.subplots()
    for law in laws:
        group = [row for row in rows if row["law"] == law]
        times = _numbers(group, "time_to_converge")[_truth(group, "converged") & _truth(group, "fov_kept")]
        if len(times):
            ax.hist(times, bins=30, histtype="step", label=f"{law} ({len(times)})")
    ax.set_xlabel("time to converge [s] (successful trials)")
    ax.set_ylabel("trials")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title("convergence times, per law (successful trials in brackets)", fontsize="small")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    _save(fig, figures / "convergence_times.png")
    report = Path(out_dir) / "report.md"
    text = (
        "# Sweep report\n\n"
        f"`{command}`: {len(rows)} trials. Success: converged with every point kept in the image at every tick. "
        "Final errors: the true camera pose at the end of the successful trials.\n\n"
        + markdown_table(rows)
        + "\n\n![outcome against the initial rotation and distance](figures/outcomes.png)\n\n"
        "![convergence times](figures/convergence_times.png)\n"
    )
    write_file_atomically(report, lambda f: f.write(text))
    return report


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    write_file_atomically(path, lambda f: fig.savefig(f, format="png", dpi=110), binary=True)
