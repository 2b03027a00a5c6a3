"""Writing a run's results as one directory that appears whole: trajectory.npz,
summary.json and figures/.

The results are written into a fresh staging directory beside `--out` (made with
mkdtemp, so nothing planted there is followed), which then takes `--out`'s place in one
rename: an atomic exchange with the earlier results where the kernel offers it
(renameat2 RENAME_EXCHANGE), else two renames, between which `--out` is briefly
absent. A reader sees the earlier results or the new ones, never a mix. Staging
directories carry their process id; those of processes that are gone are removed.
"""

import ctypes
import errno
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from drake_vs.results.figures import FIGURE_NAMES, save_figures
from drake_vs.results.png import is_our_png
from drake_vs.results.trajectory import Trajectory
from drake_vs.scenario.checks import ScenarioError
from drake_vs.scenario.schema import Scenario

RESULT_NAMES = {"trajectory.npz", "summary.json", "figures"}
_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100


def check_out_dir(out_dir: Path) -> None:
    """Raises ScenarioError unless out_dir can take a run's results: absent, or a real
    folder (not a symlink) holding nothing but an earlier run's results."""
    if out_dir.is_symlink():
        raise ScenarioError(f"{out_dir} is a symbolic link; give the folder itself as --out")
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise ScenarioError(f"{out_dir} exists and is not a folder")
    foreign = sorted(str(p.relative_to(out_dir)) for p in out_dir.rglob("*") if not _is_result(out_dir, p))
    if foreign:
        raise ScenarioError(f"{out_dir} holds {foreign[0]!r}, which is not a run's result; use another --out")


def _is_result(out_dir: Path, path: Path) -> bool:
    """Whether path, inside out_dir, is what a run writes there: the two files, the
    figures folder, and in it the figures a run draws or any PNG that says it is ours
    (nothing a user would lose in the swap)."""
    relative = path.relative_to(out_dir)
    if path.is_symlink():
        return False
    if relative.parts == ("figures",):
        return path.is_dir()
    if len(relative.parts) == 2 and relative.parts[0] == "figures":
        return path.is_file() and (relative.name in FIGURE_NAMES or is_our_png(path))
    return len(relative.parts) == 1 and relative.name in RESULT_NAMES and path.is_file()


def write_results(out_dir, trajectory: Trajectory, summary: dict, scenario: Scenario, before_commit=None) -> Path:
    """Writes the results into a staging folder beside out_dir, then puts it in out_dir's
    place (see the module's docstring). before_commit(), if given, is called just before
    and may raise to cancel. Folders made for out_dir's parent are removed again if
    nothing is committed. Returns out_dir."""
    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    parent = out_dir.absolute().parent
    made = _make_folders(parent)
    committed = False
    try:
        remove_stale_staging(parent, out_dir.name)
        staging = Path(tempfile.mkdtemp(prefix=_staging_prefix(out_dir.name, os.getpid()), dir=parent))
        os.chmod(staging, 0o777 & ~_umask())  # mkdtemp's folder is private; results are not
        try:
            with open(staging / "trajectory.npz", "xb") as f:
                np.savez_compressed(f, **trajectory.arrays())
            with open(staging / "summary.json", "x") as f:
                f.write(json.dumps(summary, indent=2) + "\n")
            (staging / "figures").mkdir()
            save_figures(trajectory, scenario, staging / "figures")
            if before_commit is not None:
                before_commit()
            check_out_dir(out_dir)  # again: it may have changed while the run was written
            _swap_in(staging, out_dir)
            committed = True
        finally:
            shutil.rmtree(staging, ignore_errors=True)  # the staging, or the earlier results swapped out
    finally:
        if not committed:
            for folder in reversed(made):
                _remove_if_empty(folder)
    return out_dir


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _staging_prefix(name: str, pid: int) -> str:
    return f".{name}.staging-{pid}-"


def remove_stale_staging(parent: Path, name: str) -> None:
    """Removes the staging folders and files for `name` in parent left by processes that
    are gone (killed before they could clean up)."""
    pattern = re.compile(rf"\.{re.escape(name)}\.staging-(\d+)-")
    for path in parent.iterdir():
        match = pattern.match(path.name)
        if match and not _alive(int(match.group(1))):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _swap_in(staging: Path, out_dir: Path) -> None:
    """Puts staging in out_dir's place; the earlier out_dir, if any, ends up at staging."""
    if not out_dir.exists():
        os.rename(staging, out_dir)
        return
    if _exchange(staging, out_dir):
        return
    aside = Path(tempfile.mkdtemp(prefix=_staging_prefix(out_dir.name, os.getpid()), dir=staging.parent))
    os.rename(out_dir, aside / "earlier")
    os.rename(staging, out_dir)
    os.rename(aside, staging)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically exchanges two paths (Linux renameat2); False where unsupported."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if result == 0:
        return True
    error = ctypes.get_errno()
    if error in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(error, os.strerror(error), str(b))


def _make_folders(folder: Path) -> list:
    """Makes folder and its missing parents; returns those it made, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    missing.reverse()
    for path in missing:
        path.mkdir()
    return missing


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def stage_file(path: Path, write, binary: bool = False) -> Path:
    """Calls write(file) on a fresh staging file beside path (mkstemp: nothing planted is
    followed) and returns the staging file's path, for commit_file. Staging files for
    path left by processes that are gone are removed first."""
    path = Path(path)
    name, parent = path.name[:64], path.absolute().parent
    remove_stale_staging(parent, name)
    fd, staging = tempfile.mkstemp(prefix=_staging_prefix(name, os.getpid()), dir=parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline="") as f:
            write(f)
    except BaseException:
        os.unlink(staging)
        raise
    return Path(staging)


def commit_file(staging: Path, path: Path) -> None:
    """Renames a staged file onto path; a symlink at path is replaced, not followed."""
    os.replace(staging, path)


def write_file_atomically(path: Path, write, binary: bool = False) -> None:
    """stage_file, then commit_file."""
    commit_file(stage_file(path, write, binary), path)
