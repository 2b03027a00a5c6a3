"""The paper's claims, measured: the tables of docs/results.md that single runs make.

`python -m drake_vs.results.claims docs/results.md` runs each row's scenario and law and
rewrites the tables between their markers; a test compares them with a fresh run. Every
figure is measured on the simulator's true poses and projections.
"""

import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from drake_vs.core.rotation import rotation_angles
from drake_vs.diagram import simulate
from drake_vs.results.summary import summarize
from drake_vs.scenario import load_scenario
from drake_vs.scenario.checks import with_overrides
from drake_vs.scenario.shipped import shipped_files

LAST_SECONDS = 20.0  # the window of the largest error column [s]
ZERO_AND_BACK_WITHIN = 1.0  # a fall of the commanded rotation to zero counts when it comes back this soon [s]

# {table: [(scenario, law)]}: the rows of each table, in order
ROWS = {
    "free-flying": [
        (scenario, law)
        for scenario in ("example1", "example2", "example2_khat", "example2_noise")
        for law in ("switching", "pbvs", "ibvs")
    ],
    "arm": [
        ("arm_example1", "switching"),
        ("arm_example1", "pbvs"),
        ("arm_example2", "switching"),
        ("arm_example2", "pbvs"),
        ("arm_experiment", "switching"),
        ("arm_experiment", "pbvs"),
        ("arm7_example2", "switching"),
    ],
    "rendered": [("example2_rendered", "switching"), ("arm_experiment_rendered", "switching")],
}
# {settings: controller fields laid over the scenario's}: the chattering table's columns
CHATTER_SETTINGS = {
    "shipped": {},
    "as Table I reads": {"hysteresis": 0.0, "dwell": 0.0},
}
CHATTER_SCENARIOS = ("example1", "example2", "example2_khat")

HEADER = (
    "| scenario | law | all points kept | converged | S3 used | closest to border (px) | switches "
    "| path / straight line (m) | largest shift per tick (px) | largest error, last 20 s (mm / deg) |"
)
CHATTER_HEADER = (
    "| scenario | settings | switches | per second | rotation to zero and back within 1 s "
    "| closest to border (px) | converged |"
)


def zero_and_back(omega: np.ndarray, period: float, within: float = ZERO_AND_BACK_WITHIN) -> int:
    """How often the commanded rotation omega (N, 3) [rad/s], one row a tick of `period`
    [s], falls to zero and comes back within `within` [s]."""
    still = np.linalg.norm(omega, axis=1) < 1e-12
    starts = np.flatnonzero(still[1:] & ~still[:-1]) + 1
    ends = np.flatnonzero(~still[1:] & still[:-1]) + 1
    return sum(1 for a in starts for b in ends[ends > a][:1] if (b - a) * period <= within)


def largest_last_errors(trajectory, seconds: float = LAST_SECONDS) -> tuple[float, float]:
    """The largest true position [m] and rotation [rad] errors over the run's last
    `seconds` [s]."""
    last = trajectory.time >= trajectory.time[-1] - seconds
    position = np.linalg.norm(trajectory.camera_position[last], axis=1).max()
    return float(position), float(rotation_angles(trajectory.camera_rotation[last]).max())


def _run(job: tuple[str, str, dict]) -> dict:
    """The figures of one row: (scenario, law, controller overrides) -> its summary plus
    the largest errors and the rotation's falls to zero."""
    name, law, controller = job
    scenario = with_overrides(load_scenario(shipped_files() / f"{name}.yaml"), law=law)
    if controller:
        scenario = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, **controller))
    trajectory = simulate(scenario)
    summary = summarize(trajectory, scenario)
    summary["largest_last_errors"] = largest_last_errors(trajectory)
    summary["zero_and_back"] = zero_and_back(trajectory.omega, scenario.controller.period)
    return summary


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _px(value: float) -> str:
    return f"{value:.1f}".replace("-", "−")


def _row(name: str, s: dict, robot: bool) -> str:
    position, rotation = s["largest_last_errors"]
    cells = [
        name,
        s["law"],
        _yes(s["fov_kept"]),
        f"{s['time_to_converge']:.1f} s" if s["converged"] else "no",
        _yes(s["ticks"]["S3"] > 0),
        _px(s["min_margin_px"]),
        str(s["switches"]),
        f"{s['path_length']:.3f} / {s['straight_line_length']:.3f}",
        f"{s['max_tick_shift_px']:.2f}",
        f"{1e3 * position:.2f} / {np.degrees(rotation):.3f}",
    ]
    if robot:
        cells.append(s["robot_status"] or "free-flying")
    return "| " + " | ".join(cells) + " |"


def _chatter_row(name: str, settings: str, s: dict) -> str:
    cells = [
        name,
        settings,
        str(s["switches"]),
        f"{s['switches_per_second']:.2f}",
        str(s["zero_and_back"]),
        _px(s["min_margin_px"]),
        f"{s['time_to_converge']:.1f} s" if s["converged"] else "no",
    ]
    return "| " + " | ".join(cells) + " |"


def _separator(header: str) -> str:
    return "|" + "---|" * (header.count("|") - 1)


def tables(executor=None) -> dict[str, str]:
    """{table: its Markdown}, each row from a fresh run (on `executor`'s processes if given)."""
    jobs = [(name, law, {}) for rows in ROWS.values() for name, law in rows]
    chatter = [(name, "switching", CHATTER_SETTINGS[k], k) for name in CHATTER_SCENARIOS for k in CHATTER_SETTINGS]
    jobs += [job[:3] for job in chatter]
    summaries = list((executor.map if executor else map)(_run, jobs))
    out, k = {}, 0
    for table, rows in ROWS.items():
        robot = table != "free-flying"
        header = HEADER + (" robot |" if robot else "")
        lines = [header, _separator(header)]
        for name, _ in rows:
            lines.append(_row(name, summaries[k], robot))
            k += 1
        out[table] = "\n".join(lines)
    lines = [CHATTER_HEADER, _separator(CHATTER_HEADER)]
    for name, _, _, settings in chatter:
        lines.append(_chatter_row(name, settings, summaries[k]))
        k += 1
    out["chattering"] = "\n".join(lines)
    return out


def begin(table: str) -> str:
    return f"<!-- {table} claims: generated by python -m drake_vs.results.claims; do not edit -->"


def end(table: str) -> str:
    return f"<!-- end of {table} claims -->"


def with_tables(text: str, generated: dict[str, str]) -> str:
    """The page `text` with each table's block between its markers replaced."""
    for table, markdown in generated.items():
        head, rest = text.split(begin(table))
        _, tail = rest.split(end(table))
        text = head + begin(table) + "\n" + markdown + "\n" + end(table) + tail
    return text


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m drake_vs.results.claims PAGE.md", file=sys.stderr)
        return 2
    page = Path(argv[0])
    with ProcessPoolExecutor(2) as executor:
        generated = tables(executor)
    page.write_text(with_tables(page.read_text(), generated))
    for markdown in generated.values():
        print(markdown, end="\n\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
