"""A sweep's results table: results.csv, one row per trial, its columns, and reading it
back strictly: every row is checked against the schema, so a resumed sweep never keeps
a corrupt or duplicated row, and a row torn by a kill is dropped."""

import csv
import os
import re
from pathlib import Path

from drake_vs.core.switching import LAWS, Mode
from drake_vs.results.writing import write_file_atomically
from drake_vs.scenario.checks import ScenarioError

COLUMNS = (
    ["trial", "law", "intrinsics_error", "pixel_noise", "lost_points", "start_angle_deg", "start_distance"]
    + ["fov_kept", "converged", "time_to_converge", "min_margin_px", "path_ratio", "max_distance_to_target"]
    + ["final_position_error", "final_rotation_error", "settled_image_error_px", "switches"]
    + [f"ticks_{mode.name}" for mode in Mode]
    + ["wall_time"]
)
# Modes added since the first tables were written: a table of earlier columns, without
# their ticks_ columns, is read as 0 ticks in them (its laws had no such modes) and is
# written back with this version's columns when a sweep resumes it.
ADDED_MODES = (Mode.FILTERED, Mode.FALLBACK)
EARLIER_COLUMNS = [name for name in COLUMNS if name not in {f"ticks_{mode.name}" for mode in ADDED_MODES}]
MAX_LINE = 4096  # characters: a row is a few hundred
_INTEGERS = {"trial", "lost_points", "switches", *(f"ticks_{mode.name}" for mode in Mode)}
_BOOLEANS = {"fov_kept", "converged"}
_OPTIONAL = {"time_to_converge"}  # empty when the trial did not converge
_UNBOUNDED = {"path_ratio", "min_margin_px"}  # nan (no straight line) or -inf (behind the camera) can be true
_INTEGER = re.compile(r"-?[0-9]+")
_NUMBER = re.compile(r"-?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?|nan|-?inf")  # as Python's csv writes floats


def _check_value(name: str, text: str) -> None:
    """Raises ValueError unless text is a valid value of column `name`."""
    if name == "law":
        if text not in LAWS:
            raise ValueError(f"law {text!r} is not one of {', '.join(LAWS)}")
    elif name in _BOOLEANS:
        if text not in ("True", "False"):
            raise ValueError(f"{name} is {text!r}, not True or False")
    elif name in _OPTIONAL and text == "":
        return
    elif name in _INTEGERS:
        if not _INTEGER.fullmatch(text):
            raise ValueError(f"{name} is {text!r}, not an integer")
    else:
        if not _NUMBER.fullmatch(text):
            raise ValueError(f"{name} is {text!r}, not a number")
        if text in ("nan", "inf", "-inf") and name not in _UNBOUNDED:
            raise ValueError(f"{name} is {text}, not a finite number")


def row_key(row: dict) -> tuple:
    """The Trial.key of a row read back from the table (all values as text)."""
    return (
        int(row["trial"]),
        row["law"],
        float(row["intrinsics_error"]),
        float(row["pixel_noise"]),
        int(row["lost_points"]),
    )


def read_table(path: Path) -> list[dict]:
    """The rows of a results table, each a dict of text by column.

    A last line without its newline is a row torn by an interrupt or a kill and is
    dropped, if it is the beginning of a valid row. Anything else that does not fit the
    schema (another header, a bad value, a wrong number of fields, bytes that are not
    text, a trial twice) raises ScenarioError naming the line; nothing is changed.
    """
    path = Path(path)
    if path.is_symlink():
        raise ScenarioError(f"{path} is a symbolic link; a results table must be a plain file")
    if not path.exists():
        return []
    lines = path.read_bytes().split(b"\n")
    torn = lines.pop()  # empty when the file ends with its newline
    rows, seen, columns = [], {}, COLUMNS
    for number, raw in enumerate(lines, start=1):
        fields = _fields(path, number, raw)
        if number == 1:
            if fields not in (COLUMNS, EARLIER_COLUMNS):
                raise ScenarioError(f"{path} has other columns than this version writes; use another --out")
            columns = fields
            continue
        if len(fields) != len(columns):
            raise ScenarioError(f"{path} line {number}: {len(fields)} fields, {len(columns)} expected")
        row = dict.fromkeys(COLUMNS, "0") | dict(zip(columns, fields, strict=True))
        try:
            for name, text in row.items():
                _check_value(name, text)
        except ValueError as e:
            raise ScenarioError(f"{path} line {number}: {e}") from None
        key = row_key(row)
        if key in seen:
            raise ScenarioError(f"{path} line {number}: the same trial as line {seen[key]}")
        seen[key] = number
        rows.append(row)
    if torn:
        _check_torn(path, len(lines) + 1, torn, columns)
    return rows


def _fields(path: Path, number: int, raw: bytes) -> list:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path} line {number}: not text (bytes that are not UTF-8)") from None
    if len(text) > MAX_LINE:
        raise ScenarioError(f"{path} line {number}: {len(text)} characters, longer than any row")
    try:
        return next(csv.reader([text]), [])
    except csv.Error as e:
        raise ScenarioError(f"{path} line {number}: {e}") from None


def _check_torn(path: Path, number: int, raw: bytes, columns: list) -> None:
    """Raises ScenarioError unless the unfinished last line is the start of a valid line
    (its last field may be cut anywhere, so only the fields before it are checked)."""
    fields = _fields(path, number, raw)
    if len(fields) > len(columns):
        raise ScenarioError(f"{path} line {number}: {len(fields)} fields, {len(columns)} expected")
    try:
        for name, text in zip(columns, fields[:-1], strict=False):
            if number == 1 and text != name:
                raise ValueError("the header is not this version's")
            if number > 1:
                _check_value(name, text)
    except ValueError as e:
        raise ScenarioError(f"{path} line {number}: {e}") from None


def write_table(path: Path, rows: list[dict]) -> None:
    """Writes the whole table atomically (a fresh staging file renamed onto it)."""

    def write(f):
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)

    write_file_atomically(path, write)


def append_rows(path: Path):
    """The table opened for appending rows, never through a symbolic link: (file, writer)."""
    f = os.fdopen(os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW), "a", newline="")
    return f, csv.DictWriter(f, fieldnames=COLUMNS)
