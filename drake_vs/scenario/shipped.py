"""The scenario and sweep files shipped with the package (the repository's diagrams/)."""

from importlib.resources import files
from pathlib import Path


def shipped_files() -> Path:
    """The folder of the shipped files, in a source tree or an installed wheel."""
    return Path(str(files("drake_vs.diagrams")))


def resolve(name: str) -> Path:
    """A scenario or sweep file: `name` as a path when it exists, else the shipped file
    of that name (".yaml" optional), else `name` as given (for the loader to report)."""
    path = Path(name)
    if path.exists():
        return path
    for candidate in (name, f"{name}.yaml"):
        shipped = shipped_files() / candidate
        if path.parent == Path(".") and shipped.is_file():
            return shipped
    return path
