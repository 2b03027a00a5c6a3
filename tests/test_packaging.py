"""The wheel: a plain (not editable) install runs the main command with the shipped scenarios."""

import json
import subprocess
import sys
import sysconfig
import zipfile

from conftest import ROOT


def test_the_wheel_runs_the_main_command_from_a_fresh_venv(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, ROOT], check=True)
    (wheel,) = wheels.glob("drake_vs-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"drake_vs/diagrams/example2.yaml", "drake_vs/diagrams/sweep_global.yaml"} <= names
    assert "drake_vs/diagrams/benchmark.yaml" in names
    models = ("pa10/pa10.urdf", "arm7/arm7.urdf", "marker/icosphere.obj")
    assert {f"drake_vs/carriers/models/{m}" for m in models} <= names
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True)
    (site,) = (venv / "lib").glob("python*/site-packages")
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", site, wheel], check=True)
    # The dependencies come from this environment; its own (editable) drake_vs does not,
    # because .pth files in a directory added this way are not run.
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    python = venv / "bin" / "python"
    where = subprocess.run(
        [python, "-c", "import drake_vs; print(drake_vs.__file__)"], cwd=tmp_path, capture_output=True, text=True
    )
    assert where.stdout.startswith(str(site)), where.stdout + where.stderr
    run = subprocess.run(
        [python, "-m", "drake_vs.simulate_cli", "--out", "out", "--duration", "3"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "compiling the servo's kernels" in run.stderr  # a fresh install has no compiled kernels yet
    assert run.stdout.startswith("example2.yaml -> out/")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["fov_kept"]
    arm = subprocess.run(
        [python, "-m", "drake_vs.simulate_cli", "arm7_example2", "--out", "arm", "--duration", "0.5"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert arm.returncode == 0, arm.stderr
    # The arm's own kernels compile on its first run (before its simulation); a second
    # run finds them, and the servo's, cached.
    again = subprocess.run(arm.args, cwd=tmp_path, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "compiling" not in again.stderr
