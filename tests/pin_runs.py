"""Writes runs into tests/data/pinned_runs.npz, which test_systems.py pins:
python tests/pin_runs.py [NAME ...] (default: every pinned example), keeping the others.

For each shipped scenario NAME: the mode sequence, and the camera pose [p_WC, R_WC] and
twist every 10th tick; on the arm, also the joint positions q every 10th tick.
"""

import sys
from pathlib import Path

import numpy as np

from drake_vs.diagram import simulate
from drake_vs.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
PINNED = ROOT / "tests" / "data" / "pinned_runs.npz"
EXAMPLES = ("example1", "example2", "example2_khat", "arm_example1", "arm_example2")


def pinned_run(name: str) -> dict:
    """The pinned arrays of one shipped scenario, keyed NAME_state, NAME_pose, ..."""
    tr = simulate(load_scenario(ROOT / "diagrams" / f"{name}.yaml"))
    run = {
        "state": tr.state.astype(np.int8),
        "pose": np.hstack((tr.camera_position, tr.camera_rotation.reshape(-1, 9)))[::10],
        "twist": np.hstack((tr.omega, tr.v))[::10],
    }
    if tr.arm is not None:
        run["q"] = tr.arm.q[::10]
    return {f"{name}_{key}": value for key, value in run.items()}


def main(names) -> None:
    pinned = dict(np.load(PINNED)) if PINNED.exists() else {}
    for name in names or EXAMPLES:
        pinned.update(pinned_run(name))
    np.savez_compressed(PINNED, **pinned)


if __name__ == "__main__":
    main(sys.argv[1:])
