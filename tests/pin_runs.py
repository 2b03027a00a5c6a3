"""The pinned runs that test_systems.py checks, and the spread of their arithmetic.

    python tests/pin_runs.py [NAME ...]   rewrite the pins of NAME (default: every pinned
                                          example) in tests/data/pinned_runs.npz
    python tests/pin_runs.py --spread     run the pinned examples under each ARITHMETIC
                                          setting and record the largest difference
                                          between any two runs (the pins included) in
                                          tests/data/pin_spread.json

For each shipped scenario NAME: the mode sequence, and the camera pose [p_WC, R_WC] and
twist every 10th tick; on the arm, also the joint positions q every 10th tick.

The last bits of a run differ between machines (the BLAS kernels, numpy's SIMD loops and
the C library's maths are chosen by the CPU), and a switching trajectory grows them:
Example 2 with K_hat ends about 2e-9 apart. The pins therefore hold the modes exactly
(each switch within a tick) and the states within SPREAD_MARGIN times the spread that
--spread measured, on this machine's settings and on every machine it was run on since.
"""

import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PINNED = ROOT / "tests" / "data" / "pinned_runs.npz"
SPREAD = ROOT / "tests" / "data" / "pin_spread.json"
EXAMPLES = ("example1", "example2", "example2_khat", "arm_example1", "arm_example2")
STATES = ("pose", "twist", "q")
# The tolerance of a pinned state over the largest spread measured. 100 leaves two orders
# of magnitude for machines not measured; a change of behaviour still shows far above it
# (a rotation gain changed by one part in 10^5 moves Example 1's poses by 2e-6, 25 times
# SPREAD_MARGIN times the pose spread: test_systems.py checks it).
SPREAD_MARGIN = 100.0

# Settings that change this machine's arithmetic as another CPU's would (x86-64 only, but
# numba's): numba's target CPU; OpenBLAS's kernels; numpy's SIMD loops; and the C
# library's maths without its FMA and AVX2 variants. The last is all of them at once.
_OLD_NUMPY = "AVX512F AVX512CD AVX512_SKX AVX2 FMA3 AVX F16C"
ARITHMETIC = {
    "native": {},
    "numba generic CPU": {"NUMBA_CPU_NAME": "generic"},
    "numba haswell CPU": {"NUMBA_CPU_NAME": "haswell"},
    "OpenBLAS Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "OpenBLAS Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy without AVX": {"NPY_DISABLE_CPU_FEATURES": _OLD_NUMPY},
    "libm without FMA": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
    "an old x86-64 CPU": {
        "NUMBA_CPU_NAME": "generic",
        "OPENBLAS_CORETYPE": "Prescott",
        "NPY_DISABLE_CPU_FEATURES": _OLD_NUMPY,
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA",
    },
}


def arithmetic_settings() -> dict[str, dict]:
    """ARITHMETIC, on other machines than x86-64 only numba's generic CPU."""
    if platform.machine() in ("x86_64", "AMD64"):
        return ARITHMETIC
    return {"native": {}, "numba generic CPU": {"NUMBA_CPU_NAME": "generic"}}


def pinned_run(name: str) -> dict:
    """The pinned arrays of one shipped scenario, keyed NAME_state, NAME_pose, ..."""
    from drake_vs.diagram import simulate
    from drake_vs.scenario import load_scenario

    return pin_arrays(name, simulate(load_scenario(ROOT / "diagrams" / f"{name}.yaml")))


def pin_arrays(name: str, tr) -> dict:
    """What is pinned of a run (a Trajectory) of `name`, keyed NAME_state, NAME_pose, ..."""
    run = {
        "state": tr.state.astype(np.int8),
        "pose": np.hstack((tr.camera_position, tr.camera_rotation.reshape(-1, 9)))[::10],
        "twist": np.hstack((tr.omega, tr.v))[::10],
    }
    if tr.arm is not None:
        run["q"] = tr.arm.q[::10]
    return {f"{name}_{key}": value for key, value in run.items()}


def mode_segments(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The modes of a run in the order they were entered, and the tick each began."""
    starts = np.flatnonzero(np.diff(states, prepend=np.int8(-1)) != 0)
    return states[starts], starts


def tolerances() -> dict[str, float]:
    """The tolerance of each pinned state: SPREAD_MARGIN times its measured spread."""
    spread = json.loads(SPREAD.read_text())["spread"]
    return {key: SPREAD_MARGIN * spread[key] for key in STATES}


def check_against_pins(name: str, run: dict, pinned, atol: dict[str, float] | None) -> None:
    """Raises AssertionError unless the run of `name` has the pinned modes, entered in the
    same order with each switch within a tick, and its states within atol of the pins
    (None: the modes only)."""
    states, expected = run[f"{name}_state"], pinned[f"{name}_state"]
    assert len(states) == len(expected), f"{name}: {len(states)} ticks, {len(expected)} pinned"
    modes, starts = mode_segments(states)
    modes_pinned, starts_pinned = mode_segments(expected)
    np.testing.assert_array_equal(modes, modes_pinned, err_msg=f"{name}: the sequence of modes")
    late = np.abs(starts - starts_pinned)
    assert late.max() <= 1, f"{name}: switch {int(late.argmax())} is {int(late.max())} ticks off its pin"
    for key in STATES if atol is not None else ():
        if f"{name}_{key}" in run:
            np.testing.assert_allclose(
                run[f"{name}_{key}"], pinned[f"{name}_{key}"], rtol=0, atol=atol[key], err_msg=f"{name} {key}"
            )


def measure_spread() -> dict:
    """Runs every pinned example under each arithmetic setting (a process each) and
    returns the largest difference of each state between any two runs, the pins and
    the spread recorded before included."""
    runs = {"pinned": dict(np.load(PINNED))}
    with tempfile.TemporaryDirectory() as folder:
        for label, env in arithmetic_settings().items():
            path = Path(folder) / "run.npz"
            command = [sys.executable, __file__, "--write-to", str(path)]
            subprocess.run(command, check=True, env=os.environ | env)
            runs[label] = dict(np.load(path))
            print(f"ran the pinned examples with {label}", file=sys.stderr)
    for run_a, run_b in itertools.combinations(runs.values(), 2):
        for name in EXAMPLES:
            check_against_pins(name, run_a, run_b, None)  # the same modes everywhere
    earlier = json.loads(SPREAD.read_text()) if SPREAD.exists() else {"spread": {}, "machines": []}
    spread = {}
    for key in STATES:
        arrays = [[run[k] for k in sorted(run) if k.endswith(f"_{key}")] for run in runs.values()]
        measured = max(
            np.abs(x - y).max() for a, b in itertools.combinations(arrays, 2) for x, y in zip(a, b, strict=True)
        )
        spread[key] = float(max(measured, earlier["spread"].get(key, 0.0)))
    machine = f"{platform.machine()} {platform.processor() or _cpu_name()}, numpy {np.__version__}"
    return {
        "spread": spread,
        "settings": list(arithmetic_settings()),
        "machines": sorted(set(earlier["machines"]) | {machine}),
    }


def _cpu_name() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return "unknown CPU"
    return next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), "unknown CPU")


def main(argv) -> None:
    if argv[:1] == ["--write-to"]:
        runs = {}
        for name in EXAMPLES:
            runs.update(pinned_run(name))
        np.savez(argv[1], **runs)
    elif argv == ["--spread"]:
        SPREAD.write_text(json.dumps(measure_spread(), indent=2) + "\n")
    else:
        pinned = dict(np.load(PINNED)) if PINNED.exists() else {}
        for name in argv or EXAMPLES:
            pinned.update(pinned_run(name))
        np.savez_compressed(PINNED, **pinned)


if __name__ == "__main__":
    main(sys.argv[1:])
