"""The reference of the file formats, generated from their schemas: every key of a
scenario, a sweep and a benchmark file, with its type, unit, default and meaning.

A key's meaning is the comment of its field in the schema's source: the comment at the
end of its line, or the comment lines just above it. Its unit is what the comment puts
in brackets ([m], [px], [rad/s]). `python -m drake_vs.reference` prints the
page (docs/reference.md); a test fails when a key has no comment.
"""

import dataclasses
import inspect
import io
import re
import sys
import textwrap
import tokenize
import types
import typing
from functools import cache

from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.sensors import CameraConfig as DrakeCameraConfig

# Drake's own configs nested in the schemas: documented by Drake, linked to, not walked.
_PYDRAKE = "https://drake.mit.edu/pydrake/pydrake"
DRAKE_TYPES = {
    MultibodyPlantConfig: f"{_PYDRAKE}.multibody.plant.html#pydrake.multibody.plant.MultibodyPlantConfig",
    DrakeCameraConfig: f"{_PYDRAKE}.systems.sensors.html#pydrake.systems.sensors.CameraConfig",
    ModelDirective: f"{_PYDRAKE}.multibody.parsing.html#pydrake.multibody.parsing.ModelDirective",
}


@dataclasses.dataclass(frozen=True)
class Key:
    """One key of a file format: its dotted name, type, unit, default and meaning."""

    name: str
    type: str
    unit: str
    default: str
    meaning: str


@cache
def _comments(cls: type) -> dict[str, str]:
    """{field: its comment} from a dataclass's source: the comment ending its line, or
    else the comment lines just above it (above a field with a comment of its own, they
    head a group of fields, and belong to none)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # made at run time (make_dataclass): no source of its own
        return {}
    comments, above, found = {}, [], {}
    tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    lines = source.splitlines()
    for token in tokens:
        if token.type == tokenize.COMMENT:
            found[token.start[0]] = token.string.lstrip("#").strip()
    for number, line in enumerate(lines, start=1):
        match = re.match(r"\s+(\w+)\s*:", line)
        stripped = line.strip()
        if stripped.startswith("#"):
            above.append(found.get(number, ""))
            continue
        if match and not stripped.startswith(("def ", "@", "return")):
            own = found.get(number)
            if own is None and line.rstrip().endswith("("):  # a value over lines: its comment on the next
                own = found.get(number + 1)
            comments[match.group(1)] = own if own else " ".join(part for part in above if part)
        above = []
    return comments


def _type_name(annotation) -> str:
    if isinstance(annotation, str):
        return annotation
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        name = " | ".join(_type_name(a) for a in args)
        return f"{name} (optional)" if len(args) < len(typing.get_args(annotation)) else name
    if origin in (list, dict):
        return f"{origin.__name__}[{', '.join(_type_name(a) for a in typing.get_args(annotation))}]"
    return getattr(annotation, "__name__", str(annotation))


def _held(annotation) -> list:
    """The types a field's annotation holds: itself, optional, or in a list."""
    return [
        inner
        for candidate in (annotation, *typing.get_args(annotation))
        for inner in (candidate, *typing.get_args(candidate))
    ]


def _nested(annotation):
    """(the section a field holds: a dataclass of ours, itself, in a list or optional,
    or None; whether in a list)."""
    for candidate in (annotation, *typing.get_args(annotation)):
        for inner in (candidate, *typing.get_args(candidate)):
            if dataclasses.is_dataclass(inner) and inner not in DRAKE_TYPES:
                return inner, typing.get_origin(candidate) is list
    return None, False


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if dataclasses.is_dataclass(value) or type(value) in DRAKE_TYPES:
        return "(a section)"
    return "absent" if value is None else repr(value) if isinstance(value, str) else str(value)


def _unit(meaning: str) -> str:
    """The first unit in brackets in a meaning ([m], [rad/s^2, m/s^2]); a bracket that
    holds a formula or a range is none."""
    for found in re.finditer(r"(?<!\w)\[([^\]]+)\](?!\()", meaning):
        unit = found.group(1)
        if len(unit) <= 32 and not re.search(r"[*=<>]|\bmin\b|\bmax\b|^\d+(\.\d+)?\s*[,)]|^[\d., -]+$", unit):
            return unit
    return ""


def _docstring(cls: type) -> str:
    """A section's docstring, its first paragraph on one line ("" for dataclasses' own signature)."""
    doc = inspect.getdoc(cls) or ""
    return "" if doc.startswith(f"{cls.__name__}(") else doc.split("\n\n")[0].replace("\n", " ")


def keys(schema: type, prefix: str = "") -> list[Key]:
    """Every key of a dataclass schema, nested sections walked (a list of sections as
    NAME[]), in the order of the fields."""
    found = []
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        annotation = hints[f.name]
        owner = next(c for c in schema.__mro__ if f.name in c.__dict__.get("__annotations__", {}))
        meaning = _comments(owner).get(f.name, "")
        nested, is_list = _nested(annotation)
        if not meaning and nested is not None:
            meaning = _docstring(nested)
        name = f"{prefix}{f.name}"
        type_name = _type_name(annotation)
        drake = next((t for t in _held(annotation) if t in DRAKE_TYPES), None)
        if drake is not None:
            meaning += f" (Drake's [{drake.__name__}]({DRAKE_TYPES[drake]}))"
        found.append(Key(name, type_name, _unit(meaning), _default(f), meaning.strip()))
        if nested is not None:
            found += keys(nested, f"{name}[]." if is_list else f"{name}.")
    return found


def _table(rows: list[Key]) -> list[str]:
    out = ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    for k in rows:
        cells = (f"`{k.name}`", k.type, k.unit, k.default, k.meaning)
        out.append("| " + " | ".join(c.replace("\n", " ").replace("|", "\\|") for c in cells) + " |")
    return out


def formats():
    """(title, file, schema) of each documented file format."""
    from drake_vs.benchmark import BenchmarkConfig
    from drake_vs.scenario.schema import Scenario
    from drake_vs.sweep import SweepConfig

    return (
        ("Scenario files", "diagrams/example2.yaml, or one's own; drake-vs-simulate FILE", Scenario),
        ("Sweep files", "diagrams/sweep_*.yaml; drake-vs-sweep FILE", SweepConfig),
        ("Benchmark files", "diagrams/benchmark.yaml; drake-vs-benchmark FILE", BenchmarkConfig),
    )


def reference_page() -> str:
    """docs/reference.md."""
    out = [
        "# Reference: every key of the file formats",
        "",
        "Generated from the schemas (`python -m drake_vs.reference > docs/reference.md`; a test keeps it "
        "current). Lengths are in metres, angles in radians, image quantities in pixels, unless the unit says "
        "otherwise; W is the desired camera frame. A key left out takes its default; *absent* means the "
        "behaviour the meaning gives for no value. `NAME[]` is a list of sections. A scenario is "
        "loaded in layers: these defaults, then the file, then `drake-vs-simulate --set YAML`.",
    ]
    for title, where, schema in formats():
        out += ["", f"## {title}", "", f"*{where}*", "", *_table(keys(schema))]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.stdout.write(reference_page())
