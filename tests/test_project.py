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
        "import sys; import drake_vs.results.report, drake_vs.results.summary, drake_vs.results.writing, "
        "drake_vs.results.benchmark_report; "
        "print(sorted(m for m in sys.modules if m.startswith(('drake_vs.diagram', 'drake_vs.systems', "
        "'drake_vs.carriers', 'pydrake.systems.analysis'))))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_cached_kernels_are_dropped_when_any_source_of_theirs_changes(tmp_path):
    """numba would load a kernel whose callee in another file changed as it was: the
    caches of a folder go whenever one of its sources changes, and stay otherwise."""
    from drake_vs.core import KERNELS_DIGEST, drop_stale_kernels

    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    kernels = [cache / "a.f-3.py311.nbi", cache / "a.f-3.py311.1.nbc"]
    other = cache / "a.cpython-311.pyc"
    for path in (*kernels, other):
        path.write_bytes(b"cached")
    assert drop_stale_kernels(cache, tmp_path)  # no digest yet
    assert not any(path.exists() for path in kernels) and other.exists()
    assert (cache / KERNELS_DIGEST).is_file()
    kernels[0].write_bytes(b"cached")
    assert not drop_stale_kernels(cache, tmp_path) and kernels[0].exists()  # nothing changed
    (tmp_path / "b.py").write_text("y = 3\n")  # another file than the kernel's
    assert drop_stale_kernels(cache, tmp_path) and not kernels[0].exists()
    assert not drop_stale_kernels(cache, tmp_path)


def test_numba_s_cache_files_are_saved_under_an_exclusive_lock_and_loaded_under_a_shared_one(tmp_path):
    # Two processes compiling kernels of one file at once must not map their signatures to
    # one data file: a save holds the folder's lock alone, a load shares it.
    import fcntl

    from drake_vs.core import serialise_cache_files

    held = {}

    def attempt(kind):
        with open(tmp_path / "kernels.lock", "a") as other:  # another open file: another holder
            try:
                fcntl.flock(other, kind | fcntl.LOCK_NB)
            except BlockingIOError:
                return False
            return True

    class CacheFile:
        _cache_path = str(tmp_path)

        def save(self, key, data):
            held["save"] = attempt(fcntl.LOCK_SH)

        def load(self, key):
            held["load"] = attempt(fcntl.LOCK_SH), attempt(fcntl.LOCK_EX)

    serialise_cache_files(CacheFile)
    serialise_cache_files(CacheFile)  # once only
    CacheFile().save("key", b"")
    CacheFile().load("key")
    assert held == {"save": False, "load": (True, False)}
    CacheFile._cache_path = str(tmp_path / "missing")
    CacheFile().load("key")  # no folder, no lock: numba finds nothing there either
