"""The maths, in plain functions of arrays, and the servo core that steps them once per tick.

The kernels that run at every tick are compiled with numba and cached (KERNEL_CACHE):
beside these sources where that folder can be written, else in the user's cache
folder (numba's own choice), else in a private folder of the temporary directory
(drake_vs.caches); where none can be written they compile at every start.
"""

import contextlib
import fcntl
import functools
import hashlib
import os
import sys
from pathlib import Path

import numba

from drake_vs.caches import private_cache, writable

KERNELS_DIGEST = "kernels.sha256"  # beside numba's caches: the sources they were compiled from
SOURCES = Path(__file__).parent


def _user_cache() -> Path | None:
    try:
        from numba.misc.appdirs import AppDirs
    except ImportError:
        return None
    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def kernel_cache() -> Path | None:
    """The folder numba caches this package's kernels in, or None: not cached."""
    if numba.config.CACHE_DIR:  # the user's NUMBA_CACHE_DIR
        return Path(numba.config.CACHE_DIR)
    if writable(SOURCES / "__pycache__"):
        return SOURCES / "__pycache__"
    user = _user_cache()
    if user is not None and writable(user):
        return user
    private = private_cache("numba")
    if private is None:
        print("drake_vs: nowhere to cache the compiled kernels; they compile at every start", file=sys.stderr)
        return None
    numba.config.CACHE_DIR = str(private)
    return private


def drop_stale_kernels(cache: Path, folder: Path = SOURCES) -> bool:
    """numba checks a cached kernel against its own source file only, so a kernel whose
    callee in another file has changed would load stale. When the sources of the folder
    and its subfolders (the laws) differ from the digest kept in the cache, every cached
    kernel of theirs is dropped (compiled again on first use). Returns whether they were.
    A cache that cannot be written keeps its files. The user-wide and private caches
    hold each folder's kernels in a subfolder of their own."""
    sources = sorted(folder.rglob("*.py"))
    folders = sorted({path.parent for path in sources} | {folder})
    if cache == folder / "__pycache__":
        caches = [f / "__pycache__" for f in folders]
    else:
        from numba.core.caching import UserProvidedCacheLocator

        caches = [cache / UserProvidedCacheLocator.get_suitable_cache_subpath(str(f / "camera.py")) for f in folders]
    parts = (path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() for path in sources)
    digest = hashlib.sha256(b"".join(parts)).hexdigest()
    try:
        if (caches[0] / KERNELS_DIGEST).read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for kernels in caches:
            for path in kernels.glob("*.nb[ci]"):
                path.unlink(missing_ok=True)
        caches[0].mkdir(parents=True, exist_ok=True)
        (caches[0] / KERNELS_DIGEST).write_text(digest)
    except OSError:
        return False
    return True


@contextlib.contextmanager
def _locked(folder: str, kind: int):
    """An flock of `kind` on the folder's kernel lock file, held while the block runs (none
    where the folder cannot hold one: numba then finds no cache there either)."""
    try:
        lock = open(os.path.join(folder, "kernels.lock"), "a")
    except OSError:
        yield
        return
    with lock:
        fcntl.flock(lock, kind)
        yield


def serialise_cache_files(cache_file=None) -> None:
    """Makes numba's cache files safe to share between processes: a save (read the index,
    choose a data file, write both) holds an exclusive lock and a load a shared one. Two
    processes that compile kernels of one source file at once could otherwise each map
    their own signature to the same data file, and one of them later load the other's
    machine code."""
    if cache_file is None:
        from numba.core.caching import IndexDataCacheFile as cache_file
    if getattr(cache_file, "serialised", False):
        return
    save, load = cache_file.save, cache_file.load

    @functools.wraps(save)
    def locked_save(self, key, data):
        with _locked(self._cache_path, fcntl.LOCK_EX):
            return save(self, key, data)

    @functools.wraps(load)
    def locked_load(self, key):
        with _locked(self._cache_path, fcntl.LOCK_SH):
            return load(self, key)

    cache_file.save, cache_file.load, cache_file.serialised = locked_save, locked_load, True


KERNEL_CACHE = kernel_cache()
CACHE_KERNELS = KERNEL_CACHE is not None  # what every @numba.njit(cache=...) of the package says
if CACHE_KERNELS:
    serialise_cache_files()
    drop_stale_kernels(KERNEL_CACHE)
