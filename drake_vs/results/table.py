"""A sweep's results table: results.csv, one row per trial, its columns, and reading it
back strictly: every row is checked against the schema, so a resumed sweep never keeps
a corrupt or duplicated row, and a row torn by a kill is dropped."""

import csv
import os
import re
import time
from pathlib import Path

from drake_vs.core.laws import NAMES
from drake_vs.core.switching import Mode
from drake_vs.results.trajectory import CarrierStatus
from drake_vs.results.writing import write_file_atomically
from drake_vs.scenario.checks import ScenarioError

# The dimensions a sweep runs every combination of, in the order of their columns.
DIMENSIONS = (
    "intrinsics_error",
    "pixel_noise",
    "lost_points",
    "latency",
    "frame_drop",
    "outliers",
    "robot",
    "hand_eye_error",
)
CHAIN_DIMENSIONS = ("latency", "frame_drop", "outliers")  # the camera's chain: added with its columns
CHAIN_COLUMNS = ("wrong_matches_accepted", "max_frame_age")
ARM_DIMENSIONS = ("robot", "hand_eye_error")  # the arm: added with its columns
ARM_COLUMNS = ("robot_status", "peak_joint_speed", "peak_joint_acceleration", "path_room")
# The benchmark's figures of a run (results.summary): added with their columns.
MOTION_COLUMNS = (
    "time_to_5_percent",
    "image_path_px",
    "peak_rotation_speed",
    "peak_translation_speed",
    "peak_commanded_acceleration_rotation",
    "peak_commanded_acceleration_translation",
    "peak_commanded_jerk_rotation",
    "peak_commanded_jerk_translation",
    "wall_time_per_tick",
)
# How the run ended (the last tick's Mode), and the guard of assumption 1 (core.speed):
# the ticks it set the twist's factor, its least factor there (1: it never acted), and a
# point's largest motion over the latency and one tick on the true image [px].
GUARD_COLUMNS = ("end_mode", "guard_ticks", "least_guard_factor", "max_latency_shift_px")
COLUMNS = (
    ["trial", "law", *DIMENSIONS, "start_angle_deg", "start_distance"]
    + ["fov_kept", "converged", "time_to_converge", "min_margin_px", "path_ratio", "max_distance_to_target"]
    + ["final_position_error", "final_rotation_error", "settled_image_error_px", "switches", *CHAIN_COLUMNS]
    + [f"ticks_{mode.name}" for mode in Mode]
    + [*ARM_COLUMNS, *MOTION_COLUMNS, *GUARD_COLUMNS, "wall_time"]
)
# The columns of earlier tables, each read with 0 in the columns it lacks (its sweep had
# no such modes, a perfect camera's chain: no latency, loss or wrong match, and the base's
# carrier, calibrated) and written back with this version's columns when a sweep resumes
# it: before how a run ended and the guard (empty: not measured), before the
# benchmark's figures of a run and the arm's previewed room (both empty: not measured),
# before the arm's columns, before the camera's chain too, and before the CBF laws' modes
# too.
ADDED_MODES = (Mode.FILTERED, Mode.FALLBACK)
_BEFORE_GUARD = [name for name in COLUMNS if name not in GUARD_COLUMNS]
_BEFORE_MOTION = [name for name in _BEFORE_GUARD if name not in MOTION_COLUMNS]
_BEFORE_PATH_ROOM = [name for name in _BEFORE_MOTION if name != "path_room"]
_BEFORE_ARM = [name for name in _BEFORE_GUARD if name not in (*ARM_DIMENSIONS, *ARM_COLUMNS)]
_BEFORE_CHAIN = [name for name in _BEFORE_ARM if name not in (*CHAIN_DIMENSIONS, *CHAIN_COLUMNS)]
EARLIER_COLUMNS = (
    _BEFORE_GUARD,
    _BEFORE_MOTION,
    _BEFORE_PATH_ROOM,
    _BEFORE_ARM,
    _BEFORE_CHAIN,
    [name for name in _BEFORE_CHAIN if name not in {f"ticks_{mode.name}" for mode in ADDED_MODES}],
)
MAX_LINE = 4096  # characters: a row is a few hundred
_INTEGERS = {"trial", "lost_points", "switches", "wrong_matches_accepted", "guard_ticks"}
_INTEGERS |= {f"ticks_{mode.name}" for mode in Mode}
_BOOLEANS = {"fov_kept", "converged"}
# Empty when the trial did not converge (or reach 5 % of its first image error), had no
# frame, or no arm, or for a trial run before its column was.
_OPTIONAL = {"time_to_converge", "max_frame_age", "peak_joint_speed", "peak_joint_acceleration", "path_room"}
_OPTIONAL |= {*MOTION_COLUMNS, *GUARD_COLUMNS}
_END_MODES = ("", *(mode.name for mode in Mode))  # empty: a trial run before its column was
_ROBOT_STATUSES = ("", *(status.name.lower() for status in CarrierStatus))  # empty: no arm
_ROBOT_NAME = re.compile(r"[^\x00-\x1f,\"]*")  # a scenario file's name as the sweep lists it; empty: the base's
_UNBOUNDED = {"path_ratio", "min_margin_px"}  # nan (no straight line) or -inf (behind the camera) can be true
# A column an earlier table lacks, as 0 (its sweep had none of it), in the form the csv
# writer gives, so that a table read and written back keeps its text; empty where 0
# would be a measurement it did not make (the oldest frame acted on).
_FILL = {
    name: "" if name in (*_OPTIONAL, "robot", "robot_status", "end_mode") else ("0" if name in _INTEGERS else "0.0")
    for name in COLUMNS
}
_INTEGER = re.compile(r"-?[0-9]+")
_NUMBER = re.compile(r"-?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?|nan|-?inf")  # as Python's csv writes floats


def _check_value(name: str, text: str) -> None:
    """Raises ValueError unless text is a valid value of column `name`."""
    if name == "law":
        if text not in NAMES and not text.isidentifier():  # a law of one's own: a name
            raise ValueError(f"law {text!r} is not one of {', '.join(NAMES)} (cbf_NAME, or a law of one's own)")
    elif name == "robot_status":
        if text not in _ROBOT_STATUSES:
            raise ValueError(f"robot_status {text!r} is not one of {', '.join(_ROBOT_STATUSES[1:])} (or empty)")
    elif name == "end_mode":
        if text not in _END_MODES:
            raise ValueError(f"end_mode {text!r} is not one of {', '.join(_END_MODES[1:])} (or empty)")
    elif name == "robot":
        if not _ROBOT_NAME.fullmatch(text) or len(text) > 255:
            raise ValueError(f"robot {text!r} is not a scenario file's name")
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


def check_row(row: dict) -> None:
    """Raises ValueError unless the row (values as a sweep makes them), as the table
    writes it, is one read_table reads back."""
    for name in COLUMNS:
        value = row[name]
        _check_value(name, "" if value is None else str(value))  # as csv.DictWriter writes it


def row_key(row: dict) -> tuple:
    """The Trial.key of a row read back from the table (all values as text)."""
    dimensions = (
        row[name] if name == "robot" else int(row[name]) if name in _INTEGERS else float(row[name])
        for name in DIMENSIONS
    )
    return (int(row["trial"]), row["law"], *dimensions)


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
            if fields != COLUMNS and fields not in EARLIER_COLUMNS:
                raise ScenarioError(f"{path} has other columns than this version writes; use another --out")
            columns = fields
            continue
        if len(fields) != len(columns):
            raise ScenarioError(f"{path} line {number}: {len(fields)} fields, {len(columns)} expected")
        row = _FILL | dict(zip(columns, fields, strict=True))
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


class GrowingTable:
    """A results table that a sweep appends to, row by row, flushed: the rows known to this
    process (those read at the start, and those appended since, keyed by row_key) and the
    file they are appended to. When the file at the path is no longer the one being
    appended to (an editor's save, a sync tool's copy, a removal), that is noticed at
    the next row: the rows known and those of the file now there are written at the path
    together, and appending goes on in that file. A file there that is not this sweep's
    table (`belongs` says which keys are) is left as it is: ScenarioError, with the rows
    known written beside it, in a new results.recovered-TIME.csv.

    Used as a context manager: the file is closed at the end."""

    def __init__(self, path: Path, belongs):
        self.path = Path(path)
        self._belongs = belongs
        self.rows = {row_key(row): row for row in read_table(self.path)}
        write_table(self.path, list(self.rows.values()))  # drops a row torn by an interrupt
        self._open()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._file.close()

    def _open(self) -> None:
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
        self._file = os.fdopen(fd, "a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=COLUMNS)
        self._identity = _identity(os.fstat(fd))

    def _replaced(self) -> bool:
        try:
            return _identity(os.stat(self.path, follow_symlinks=False)) != self._identity
        except FileNotFoundError:
            return True

    def append(self, row: dict) -> None:
        """Appends a row, flushed, after joining the table again if it was replaced."""
        if self._replaced():
            self._rejoin()
        self._writer.writerow(row)
        self._file.flush()
        self.rows[row_key(row)] = row
        if self._replaced():  # while the row was written
            self._rejoin()

    def _rejoin(self) -> None:
        """Writes the rows known, and those of the file now at the path, at the path."""
        self._file.close()
        self._write(self._merged(), key=None)
        self._open()

    def _merged(self) -> list[dict]:
        try:
            found = read_table(self.path)
            strangers = [row for row in found if not self._belongs(row_key(row))]
            if strangers:
                raise ScenarioError(f"{self.path}: a trial that is not in this sweep ({row_key(strangers[0])})")
        except ScenarioError as e:
            recovered = self.path.with_name(f"results.recovered-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.csv")
            write_table(recovered, list(self.rows.values()))
            raise ScenarioError(
                f"{self.path} was replaced during the sweep by a file that is not its table ({e}); the "
                f"{len(self.rows)} trials known are in {recovered}"
            ) from None
        return list(({row_key(row): row for row in found} | self.rows).values())

    def _write(self, rows: list[dict], key) -> tuple:
        write_table(self.path, sorted(rows, key=key) if key else rows)
        return _identity(os.stat(self.path, follow_symlinks=False))

    def finish(self, key, expected: set, attempts: int = 3) -> None:
        """Writes the table sorted by `key`, and checks that the file at the path is the
        one written and holds every `expected` trial (row keys); it is written again
        while it is not, `attempts` times at most, then ScenarioError."""
        self._file.close()
        for _ in range(attempts):
            written = self._write(self._merged() if self._replaced() else list(self.rows.values()), key)
            try:
                same = _identity(os.stat(self.path, follow_symlinks=False)) == written
                present = {row_key(row) for row in read_table(self.path)}
            except (OSError, ScenarioError):
                same, present = False, set()
            missing = expected - present
            if same and not missing:
                return
            self._identity = written
        raise ScenarioError(
            f"{self.path} kept being replaced while the sweep wrote it ({len(missing)} trials missing); "
            "run the sweep again to fill it in"
        )


def _identity(info: os.stat_result) -> tuple:
    return info.st_dev, info.st_ino
