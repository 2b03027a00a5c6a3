"""The maths, in plain functions of arrays, and the servo core that steps them once per tick."""

import hashlib
from pathlib import Path

KERNELS_DIGEST = "kernels.sha256"  # beside numba's caches: the sources they were compiled from


def drop_stale_kernels(folder: Path = Path(__file__).parent) -> bool:
    """numba checks a cached kernel against its own source file only, so a kernel whose
    callee in another file has changed would load stale. When the folder's sources
    differ from the digest kept beside its caches, every cached kernel of the folder is
    dropped (compiled again on first use). Returns whether they were. A folder that
    cannot be written keeps its caches (numba then caches elsewhere, per installed file)."""
    cache = folder / "__pycache__"
    digest = hashlib.sha256(b"".join(path.read_bytes() for path in sorted(folder.glob("*.py")))).hexdigest()
    try:
        if (cache / KERNELS_DIGEST).read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for path in cache.glob("*.nb[ci]"):
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        (cache / KERNELS_DIGEST).write_text(digest)
    except OSError:
        return False
    return True


drop_stale_kernels()
