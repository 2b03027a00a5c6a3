"""Writes tests/data/pinned_runs.npz, the runs test_systems.py pins: python tests/pin_runs.py.

The mode sequence of each paper example, and its camera pose [p_WC, R_WC] and twist
every 10th tick.
"""

from pathlib import Path

import numpy as np

from drake_vs.diagram import simulate
from drake_vs.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("example1", "example2", "example2_khat")


def main() -> None:
    pinned = {}
    for name in EXAMPLES:
        tr = simulate(load_scenario(ROOT / "diagrams" / f"{name}.yaml"))
        pinned[f"{name}_state"] = tr.state.astype(np.int8)
        pinned[f"{name}_pose"] = np.hstack((tr.camera_position, tr.camera_rotation.reshape(-1, 9)))[::10]
        pinned[f"{name}_twist"] = np.hstack((tr.omega, tr.v))[::10]
    np.savez_compressed(ROOT / "tests" / "data" / "pinned_runs.npz", **pinned)


if __name__ == "__main__":
    main()
