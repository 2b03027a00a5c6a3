"""Figures as PNG files that say they are ours: the one way every command writes a figure,
and the test of whether a PNG on disk may be replaced."""

import os
import stat
from pathlib import Path

SOFTWARE = "drake_vs"  # the PNG's Software text chunk
_MARK = b"tEXtSoftware\x00" + SOFTWARE.encode()
_HEAD = 4096  # bytes: the text chunks come before the image data


def save_png(fig, file, dpi: int = 120) -> None:
    """Writes a matplotlib Figure as a PNG to a path or an open binary file, marked as
    this package's (light compression: a little larger, written in a fraction of the time)."""
    fig.savefig(file, format="png", dpi=dpi, metadata={"Software": SOFTWARE}, pil_kwargs={"compress_level": 2})


def is_our_png(path) -> bool:
    """Whether path is a regular file holding a PNG that save_png wrote."""
    try:
        fd = os.open(Path(path), os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except OSError:
        return False
    with os.fdopen(fd, "rb") as f:
        return stat.S_ISREG(os.fstat(fd).st_mode) and _MARK in f.read(_HEAD)
