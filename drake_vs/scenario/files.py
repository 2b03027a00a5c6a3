"""Reading the files a user names: regular files of bounded size only, and YAML of bounded
depth and expansion, without duplicate keys or quoted numbers.

A FIFO, a device or a folder given as a file would block or never end; a YAML file of
nested aliases (a "billion laughs") expands a few kilobytes into gigabytes; a key given
twice silently loses its first value; a Python file of one's own (a law, a policy) may
fail in any way when run. Each is a ScenarioError naming it in one line.
"""

import dataclasses
import importlib.util
import os
import re
import stat
import sys
import types
import typing
from pathlib import Path

import numpy as np
import yaml

MAX_FILE_BYTES = 16 * 2**20  # a scenario of 4096 points is about 150 kB
MAX_YAML_DEPTH = 32  # nested mappings and lists; a scenario needs about 8
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's, where PyYAML has it: ten times faster
MAX_YAML_NODES = 200_000  # values once every alias is expanded; 4096 points are about 20,000


class ScenarioError(ValueError):
    """A scenario (or sweep, or model) that cannot be used; the message names the problem."""


def regular_file(path, what: str) -> Path:
    """path, if it names a regular file (through symbolic links); else ScenarioError."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read {what}: {e.strerror}") from None
    if not stat.S_ISREG(mode):
        raise ScenarioError(f"{path}: cannot read {what}: not a regular file")
    return path


def read_text(path, what: str) -> str:
    """The UTF-8 text of a regular file of at most MAX_FILE_BYTES. It is opened without
    blocking, so that a FIFO put in its place after regular_file looked is refused too."""
    path = regular_file(path, what)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read {what}: {e.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{path}: cannot read {what}: not a regular file")
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: {what} is {info.st_size:,} bytes; at most {MAX_FILE_BYTES:,} are read")
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: {what} is more than {MAX_FILE_BYTES:,} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: cannot read {what}: not UTF-8 text") from None


def error_line(error: BaseException) -> str:
    """An exception as one line: its type and the first line of its message."""
    said = str(error).strip().splitlines()
    return f"{type(error).__name__}{': ' + said[0] if said else ''}"


def python_module(path, name: str, what: str):
    """The module `name` (put in sys.modules) that a Python file of at most MAX_FILE_BYTES
    defines, run once (read_text). Running it may fail in any way, SystemExit and
    KeyboardInterrupt too: a ScenarioError naming the file in one line."""
    source = read_text(path, what)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # for the dataclasses and kernels it defines
    try:
        exec(compile(source, str(path), "exec"), module.__dict__)
    except (Exception, SystemExit, KeyboardInterrupt) as e:  # each told in a line
        sys.modules.pop(name, None)
        raise ScenarioError(f"{path}: {error_line(e)}") from None
    return module


def parse_yaml(path, text: str):
    """The YAML document of text as a node graph (yaml.compose, aliases shared), after
    checking its depth and expanded size on the event stream, which takes no recursion
    and no expansion; then that no mapping has a key twice. ScenarioError names the line
    of any problem."""
    try:
        _check_shape(path, yaml.parse(text, Loader=_LOADER))
        node = yaml.compose(text, Loader=_LOADER)  # in libyaml, recursive: after the depth is checked
    except yaml.YAMLError as e:
        raise yaml_error(path, e) from None
    _check_keys(path, node, set())
    return node


def yaml_error(path, error: yaml.YAMLError) -> ScenarioError:
    """A YAML syntax error as a ScenarioError naming its line."""
    mark = getattr(error, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    what = str(getattr(error, "problem", None) or error).splitlines()[0]
    return ScenarioError(f"{path}: invalid YAML: {where}{what}")


def _check_shape(path, events) -> None:
    depth, nodes = 0, 0
    anchors = {}  # anchor -> the number of values it stands for
    open_anchors = []  # (anchor or None, nodes before the collection began)
    for event in events:
        if isinstance(event, yaml.AliasEvent):
            nodes += anchors.get(event.anchor, 1)
        elif isinstance(event, yaml.ScalarEvent):
            nodes += 1
            if event.anchor:
                anchors[event.anchor] = 1
            if not event.style:  # plain: it may be read as a number
                _check_digits(path, event)
        elif isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            open_anchors.append((event.anchor, nodes))
            nodes += 1
            depth = max(depth, len(open_anchors))
            if depth > MAX_YAML_DEPTH:
                raise ScenarioError(
                    f"{path}: line {event.start_mark.line + 1}: nested more than {MAX_YAML_DEPTH} levels deep"
                )
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            anchor, before = open_anchors.pop()
            if anchor:
                anchors[anchor] = nodes - before
        if nodes > MAX_YAML_NODES:
            raise ScenarioError(
                f"{path}: line {event.start_mark.line + 1}: more than {MAX_YAML_NODES:,} values once its aliases "
                "are expanded"
            )


_INTEGER = re.compile(r"[-+]?[0-9][0-9_]*(:[0-9_]+)*")  # YAML's decimal (and base 60) integers


def _check_digits(path, event) -> None:
    """Raises ScenarioError for an integer of more digits than Python reads
    (sys.get_int_max_str_digits)."""
    limit = sys.get_int_max_str_digits()
    if limit and len(event.value) > limit and _INTEGER.fullmatch(event.value):
        digits = max(len(part.replace("_", "").lstrip("+-")) for part in event.value.split(":"))
        if digits > limit:
            raise ScenarioError(
                f"{path}: line {event.start_mark.line + 1}: an integer of {digits:,} digits; at most {limit:,} are read"
            )


def _check_keys(path, node, seen: set) -> None:
    """Raises ScenarioError for a mapping, anywhere in the node graph, with a key twice
    (merged keys, <<, may be overridden: YAML says so)."""
    if node is None or id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                if key.value in first:
                    raise ScenarioError(
                        f"{path}: line {key.start_mark.line + 1}: key {key.value!r} given twice "
                        f"(first on line {first[key.value]})"
                    )
                first[key.value] = key.start_mark.line + 1
            _check_keys(path, key, seen)
            _check_keys(path, value, seen)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _check_keys(path, item, seen)


def check_unquoted_numbers(path, schema, node, prefix: str = "") -> None:
    """Raises ScenarioError for a number of the schema (a field of type float or int, or a
    list of them) written as a quoted string, which Drake's loader would take as the
    number: '0.001' is text, and a typo's quotes are no way to write a number; and for a
    list written as one text, which it would take as a list of characters. Follows the
    schema's dataclasses and the pydrake configs nested in it (their __fields__)."""
    if not isinstance(node, yaml.MappingNode):
        return
    fields = _fields(schema)
    for key, value in node.value:
        if isinstance(key, yaml.ScalarNode) and key.value in fields:
            _check_value(path, fields[key.value], value, f"{prefix}{key.value}")


def _check_value(path, kind, node, name: str) -> None:
    kind = _strip_optional(kind)
    if kind in (float, int):
        if isinstance(node, yaml.ScalarNode) and node.style in ("'", '"'):
            raise ScenarioError(
                f"{path}: line {node.start_mark.line + 1}: {name} is the quoted text {node.value!r}; "
                "write a number without quotes"
            )
    elif kind is np.ndarray or typing.get_origin(kind) is list:
        item = typing.get_args(kind)[0] if typing.get_args(kind) else float
        if isinstance(node, yaml.ScalarNode) and node.tag.endswith(":str") and node.value:
            # Drake's loader would take the text as a list of its characters
            raise ScenarioError(
                f"{path}: line {node.start_mark.line + 1}: {name} is the text {node.value!r}; write a list, "
                f"[{node.value}]"
            )
        if isinstance(node, yaml.SequenceNode):
            for i, child in enumerate(node.value):
                _check_value(path, item, child, f"{name}[{i}]")
    elif typing.get_origin(kind) in (typing.Union, types.UnionType):
        tag = node.tag.lstrip("!") if node is not None else ""
        chosen = [k for k in typing.get_args(kind) if getattr(k, "__name__", None) == tag]
        if chosen:
            check_unquoted_numbers(path, chosen[0], node, name + ".")
    elif _fields(kind):
        check_unquoted_numbers(path, kind, node, name + ".")


def _strip_optional(kind):
    args = typing.get_args(kind)
    if typing.get_origin(kind) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return kind


def _fields(schema) -> dict:
    """name -> type of a dataclass's fields, or of a pydrake config's (__fields__)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints.get(f.name, f.type) for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}
