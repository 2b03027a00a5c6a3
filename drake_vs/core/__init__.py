"""The maths, in plain functions of arrays, and the servo core that steps them once per tick.

The kernels that run at every tick are compiled with numba and cached (KERNEL_CACHE):
beside these sources where that folder can be written, else in the user's cache
folder (numba's own choice), else in a private folder of the temporary directory
(drake_vs.caches); where none can be written they compile at every start.
"""

import hashlib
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
    callee in another file has changed would load stale. When the folder's sources
    differ from the digest kept in the cache, every cached kernel of the folder is
    dropped (compiled again on first use). Returns whether they were. A cache that
    cannot be written keeps its files. The user-wide and private caches hold the
    folder's kernels in a subfolder of their own."""
    if cache != folder / "__pycache__":
        from numba.core.caching import UserProvidedCacheLocator

        cache = cache / UserProvidedCacheLocator.get_suitable_cache_subpath(str(folder / "camera.py"))
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in sorted(folder.glob("*.py")))).hexdigest()
    try:
        if (cache / KERNELS_DIGEST).read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for path in cache.glob("*.nb[ci]"):
            path.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        (cache / KERNELS_DIGEST).write_text(digest)
    except OSError:
        return False
    return True


KERNEL_CACHE = kernel_cache()
CACHE_KERNELS = KERNEL_CACHE is not None  # what every @numba.njit(cache=...) of the package says
if CACHE_KERNELS:
    drop_stale_kernels(KERNEL_CACHE)
