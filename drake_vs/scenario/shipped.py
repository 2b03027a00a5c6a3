"""The scenario, sweep and benchmark files shipped with the package (the repository's
diagrams/): finding one by name, and listing them."""

import difflib
import os
import re
import shutil
import textwrap
from importlib.resources import files
from pathlib import Path

from drake_vs.scenario.files import ScenarioError

KINDS = ("scenario", "sweep", "benchmark")  # and "tuned": a benchmark's tuned speeds, listed with none
MAX_NAME_BYTES, MAX_PATH_BYTES = 255, 4095  # of a file's name and of a whole path (Linux's)


def shipped_files() -> Path:
    """The folder of the shipped files, in a source tree or an installed wheel."""
    return Path(str(files("drake_vs.diagrams")))


def kind_of(text: str) -> str:
    """What a shipped file is, from its top-level keys: a benchmark (tasks), a sweep (base),
    a benchmark's tuned speeds (laws alone), or a scenario."""
    if re.search(r"^tasks:", text, re.MULTILINE):
        return "benchmark"
    if re.search(r"^laws:", text, re.MULTILINE) and not re.search(r"^base:", text, re.MULTILINE):
        return "tuned"
    return "sweep" if re.search(r"^base:", text, re.MULTILINE) else "scenario"


def summary_line(text: str) -> str:
    """The first sentence of a file's opening comment."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    said = " ".join(lines)
    sentence = re.split(r"(?<!\bal)(?<!\be\.g)(?<!\bi\.e)\.\s+(?=[A-Z(])", said, maxsplit=1)[0].rstrip(".")
    return sentence


def shipped(kind: str) -> list[tuple[str, str]]:
    """(name, its summary line) of each shipped file of `kind`, by name."""
    found = []
    for path in sorted(shipped_files().glob("*.yaml")):
        text = path.read_text()
        if kind_of(text) == kind:
            found.append((path.stem, summary_line(text)))
    return found


def listing(kind: str, width: int | None = None) -> str:
    """The shipped files of `kind`, each its name, then what it is, wrapped at word
    boundaries to `width` columns (default: the terminal's)."""
    names = shipped(kind)
    indent = max(len(name) for name, _ in names) + 2
    width = max(width or shutil.get_terminal_size().columns, indent + 20)  # a narrow terminal: a few words a line
    return "\n".join(
        textwrap.fill(
            what,
            width,
            initial_indent=f"{name:<{indent}}",
            subsequent_indent=" " * indent,
            break_long_words=False,
            break_on_hyphens=False,
        )
        for name, what in names
    )


def resolve(name: str, kind: str = "scenario") -> Path:
    """A scenario, sweep or benchmark file: `name` as a path when it exists, else the
    shipped file of that name (".yaml" optional), else, for a name with a folder, `name`
    as given (for the loader to report). A bare name that is neither is a ScenarioError
    naming the nearest shipped file of that kind, and so is a name too long for a path."""
    path = Path(name)
    longest = max((len(os.fsencode(part)) for part in path.parts), default=0)
    if longest > MAX_NAME_BYTES or len(os.fsencode(name)) > MAX_PATH_BYTES:
        raise ScenarioError(
            f"{name[:40]}…: a {kind} file's name of {len(name):,} characters is too long "
            f"(a path has at most {MAX_NAME_BYTES} bytes a part, {MAX_PATH_BYTES} in all)"
        )
    if path.exists():
        return path
    for candidate in (name, f"{name}.yaml"):
        shipped_file = shipped_files() / candidate
        if path.parent == Path(".") and shipped_file.is_file():
            return shipped_file
    if path.parent != Path(".") or not name:
        return path
    names = [shipped_name for shipped_name, _ in shipped(kind)]
    nearest = difflib.get_close_matches(path.stem, names, n=1, cutoff=0.5)
    hint = f"did you mean {nearest[0]}? " if nearest else ""
    raise ScenarioError(
        f"{name}: cannot read {kind} file: no such file, nor a shipped {kind} of that name ({hint}--list names them)"
    )
