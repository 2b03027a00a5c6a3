"""A run's and a sweep's results: records, summaries, figures, tables and reports (no simulator).

Matplotlib keeps its font list in its configuration folder; where that cannot be
written, it goes in the package's private cache (drake_vs.caches) instead of a new
temporary folder, and a warning, at every start.
"""

import os
from pathlib import Path

from drake_vs.caches import private_cache, writable


def _matplotlib_folder() -> Path:
    """matplotlib's configuration folder, as it chooses it (MPLCONFIGDIR, else XDG)."""
    config = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(config) / "matplotlib"


if not os.environ.get("MPLCONFIGDIR") and not writable(_matplotlib_folder()):
    _folder = private_cache("matplotlib")
    if _folder is not None:
        os.environ["MPLCONFIGDIR"] = str(_folder)
