"""Project checks run by the test command: lint, format, and CI running the README's command."""

import re
import subprocess
import sys

from conftest import ROOT


def _ruff(*args):
    return subprocess.run([sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff_lint_passes():
    result = _ruff("check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_passes():
    result = _ruff("format", "--check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)
    test_command = next(c for c in commands if "pytest" in c)
    assert test_command in (ROOT / ".ci" / "run").read_text().splitlines()


def test_results_and_reports_import_no_simulator():
    """Reading a run's or a sweep's results needs no Diagram: the results layer imports
    neither the builder, nor the systems or carriers, nor Drake's Simulator. (Drake's
    framework itself comes in with MultibodyPlantConfig, which the schema nests.)"""
    code = (
        "import sys; import drake_vs.results.report, drake_vs.results.summary, drake_vs.results.writing; "
        "print(sorted(m for m in sys.modules if m.startswith(('drake_vs.diagram', 'drake_vs.systems', "
        "'drake_vs.carriers', 'pydrake.systems.analysis'))))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
