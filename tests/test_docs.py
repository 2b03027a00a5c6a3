"""The documentation: the site builds with no warning (every link and anchor checked),
and the README stays a page a newcomer reads."""

import os
import subprocess
import sys

from conftest import ROOT


def test_the_documentation_site_builds_without_a_warning(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stderr
    assert "WARNING" not in result.stderr, result.stderr
    assert (tmp_path / "site" / "reference" / "index.html").is_file()


def test_the_readme_is_short():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_the_results_page_tables_are_a_fresh_run():
    # python -m drake_vs.results.claims docs/results.md: the tables that single runs make.
    from concurrent.futures import ProcessPoolExecutor

    from drake_vs.results.claims import begin, end, tables

    page = (ROOT / "docs" / "results.md").read_text()
    with ProcessPoolExecutor(2) as executor:
        generated = tables(executor)
    for table, markdown in generated.items():
        assert page.split(begin(table))[1].split(end(table))[0].strip() == markdown, table


def test_the_largest_error_over_the_last_seconds_is_taken_from_the_window_alone():
    import types

    import numpy as np

    from drake_vs.core.rotation import rotation_exp
    from drake_vs.results.claims import largest_last_errors

    time = np.arange(0.0, 30.0, 1.0)
    position = np.zeros((30, 3))
    position[0] = [5.0, 0, 0]  # outside the last 20 s
    position[15] = [0.0, 0.003, 0.004]
    rotation = np.array([np.eye(3)] * 30)
    rotation[20] = rotation_exp(np.array([0.0, 0.0, 0.01]))
    trajectory = types.SimpleNamespace(time=time, camera_position=position, camera_rotation=rotation)
    assert np.allclose(largest_last_errors(trajectory, 20.0), (0.005, 0.01))
