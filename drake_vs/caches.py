"""Where the package keeps its caches (numba's compiled kernels, matplotlib's font list)
when the user's own folders cannot be written: an install one cannot write to and no
writable HOME, as a container run with another user's id has."""

import os
import sys
import tempfile
from pathlib import Path


def writable(folder: Path) -> bool:
    """Whether a file can be written in folder (made if missing), as numba tests it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def private_cache(name: str) -> Path | None:
    """A folder NAME in a folder of the temporary directory that this user alone owns and
    can write, said once on stderr when first made; None where there is none (another
    user's folder of that name, or a link, is never used: a cache can hold code)."""
    folder = Path(tempfile.gettempdir()) / f"drake_vs-cache-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700)
        print(f"drake_vs: nowhere else is writable; caches go in {folder}", file=sys.stderr)
    except FileExistsError:
        pass
    except OSError:
        return None
    info = os.lstat(folder)
    if folder.is_symlink() or info.st_uid != os.getuid() or info.st_mode & 0o077:
        return None
    return folder / name if writable(folder / name) else None
