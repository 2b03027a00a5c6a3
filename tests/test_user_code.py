"""A user's own code run inside the servo: a law file (controller.law_file) and a policy
file. Whatever it does, exits, interrupts, fails or answers nonsense at any tick, and
however large the file, the command stops with one line naming the file and exit status
2, and writes nothing."""

import os

import numpy as np
import pytest
from conftest import DIAGRAMS
from test_adversarial import SIMULATE, SWEEP, TINY_SWEEP, run

from drake_vs.core.law import checked_twist
from drake_vs.scenario.files import MAX_FILE_BYTES

COMPILING = "compiling the servo's kernels"  # the notice of a first run, before any error
SCENARIO = (
    (DIAGRAMS / "own_law.yaml")
    .read_text()
    .replace("law: saturated_ibvs", "law: mine")
    .replace("law_file: saturated_ibvs.py", "law_file: law.py")
    .replace("  law_parameters: {max_rotation: 0.02, max_translation: 0.005}   # rad/s, m/s\n", "")
    .replace("duration: 120", "duration: 1")
)
HEAD = "import sys\nimport numpy as np\nfrom drake_vs.core.laws import Law\nfrom drake_vs.core.switching import S1\n"
OK = "return S1, np.zeros(6), memory"


def law_file(step: str, extra: str = "") -> str:
    """A law file whose step's body is `step`, after the code `extra` (which may set the
    Law's other FIELDS)."""
    step = f"def step(spec, params, view, memory):\n    {step}\n"
    return f"{HEAD}FIELDS = {{}}\n{extra}\n{step}\nLAW = Law('mine', step, **FIELDS)\n"


def refused(tmp_path, law: str | None, expected: str, command=SIMULATE, *args) -> str:
    """Runs the scenario with the law file `law` (None: the one in tmp_path), or the sweep
    of it (command SWEEP), and asserts one line naming the file and containing `expected`,
    and exit status 2; the line."""
    if law is not None:
        (tmp_path / "law.py").write_text(law)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    if command == SWEEP:
        scenario = tmp_path / "sweep.yaml"
        scenario.write_text(
            TINY_SWEEP.replace(str(DIAGRAMS / "example2.yaml"), "scenario.yaml").replace("pbvs", "mine")
        )
    result = run(command, scenario, *args, "--out", tmp_path / "out")
    *before, last = result.stderr.strip().split("\n")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert command == SWEEP or all(COMPILING in line for line in before), result.stderr  # a sweep's progress first
    assert expected in last, result.stderr
    assert str(tmp_path / "law.py") in last, last
    return last


@pytest.mark.parametrize(
    "code, expected",
    [("sys.exit()", "law.py: SystemExit"), ("raise KeyboardInterrupt", "law.py: KeyboardInterrupt")],
    ids=["exit", "KeyboardInterrupt"],
)
def test_a_law_file_that_exits_or_interrupts_at_import_is_one_line(tmp_path, code, expected):
    refused(tmp_path, law_file(OK, code), expected)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "step, expected",
    [
        ("sys.exit()", "LAW.step failed at t = 0.000 s: SystemExit"),
        ("raise KeyboardInterrupt", "LAW.step failed at t = 0.000 s: KeyboardInterrupt"),
        ("return S1, np.full(6, np.nan) if view.time > 0.32 else np.zeros(6), memory", "t = 0.350 s: its twist"),
    ],
    ids=["exit", "KeyboardInterrupt", "NaN late in the run"],
)
def test_a_law_that_exits_or_interrupts_or_fails_mid_run_is_one_line(tmp_path, step, expected):
    refused(tmp_path, law_file(step), expected)
    assert not (tmp_path / "out").exists()


def test_a_law_that_exits_in_a_sweep_stops_it_in_one_line(tmp_path):
    last = refused(tmp_path, law_file("sys.exit(3)"), "trial 0 (mine): ", SWEEP, "--workers", 1)
    assert f"{tmp_path / 'law.py'}: LAW.step failed at t = 0.000 s: SystemExit: 3" in last, last


CONFIG = "from dataclasses import dataclass\n@dataclass\nclass Config:\n    gain: float = 1.0\n"


@pytest.mark.parametrize(
    "step, extra, expected",
    [
        ("return S1, np.zeros(3), memory", "", "its twist must be a finite twist [omega; v] of 6 real numbers, got"),
        ("return S1, None, memory", "", "its twist must be a finite twist [omega; v] of 6 real numbers, got None"),
        ("return S1, np.full(6, np.nan), memory", "", "got float64 of shape (6,): [nan, nan"),
        ("return S1, np.full(6, 1e300), memory", "", "its twist must be at most 1000 in every component"),
        ("return 99, np.zeros(6), memory", "", "its mode must be one of Mode (0 CONVERGED, 1 S1,"),
        ("return S1, np.zeros(6)", "", "it must answer (mode, twist, memory), got tuple of 2"),
        ("return S1, np.zeros(6), np.zeros(3)", "", "its memory must be a vector of 0 numbers"),
        (OK, "def size(n, p):\n    return -1\nFIELDS = {'memory_size': size}", "first memory failed"),
        (OK, "def tick(*a):\n    return np.zeros(3), a[2]\nFIELDS = {'tick': tick}", "its command must be"),
        (OK, "def params(s, c):\n    1 / 0\nFIELDS = {'params': params}", "LAW.params failed: ZeroDivisionError"),
        (
            OK,
            CONFIG + "def check(c, s):\n    raise RuntimeError('no')\nFIELDS = {'config': Config, 'check': check}",
            "LAW.check failed: RuntimeError: no",
        ),
    ],
    ids=[
        "3 numbers",
        "None",
        "NaN",
        "1e300",
        "mode 99",
        "2 values",
        "memory",
        "memory_size",
        "tick",
        "params",
        "check",
    ],
)
def test_what_a_law_answers_is_checked_in_one_line(tmp_path, step, extra, expected):
    refused(tmp_path, law_file(step, extra), expected)
    assert not (tmp_path / "out").exists()


def test_law_and_policy_files_beyond_the_size_cap_are_one_line(tmp_path):
    for name in ("law.py", "policy.py"):
        (tmp_path / name).write_text("LAW = None\n")
        os.truncate(tmp_path / name, MAX_FILE_BYTES + 1)
    last = refused(tmp_path, None, f"law file is {MAX_FILE_BYTES + 1:,} bytes")
    assert last.endswith(f"at most {MAX_FILE_BYTES:,} are read"), last
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(TINY_SWEEP.replace("[pbvs]", "[policy]\npolicy: policy.py:act"))
    result = run(SWEEP, sweep, "--out", tmp_path / "out")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert f"policy.py: policy file is {MAX_FILE_BYTES + 1:,} bytes" in result.stderr, result.stderr


def test_a_policy_action_beyond_any_camera_speed_is_refused():
    with pytest.raises(ValueError, match="an action must be at most 1000 in every component"):
        checked_twist(np.array([0, 0, 0, 0, 0, 1e300]))
    assert checked_twist([0, 0, 1000, 0, 0, -1000]).tolist() == [0, 0, 1000, 0, 0, -1000]
