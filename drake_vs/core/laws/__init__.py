"""The servo laws: one module each, registered here with one line.

A law is a `Law` (core.law): its name, its parameters (`controller.<name>` in a
scenario), its memory and its step. `cbf_NAME` is any registered law NAME through the
CBF safety filter (core.barrier); `cbf` and `cbf_ibvs` are listed beside the others,
`cbf` being PBVS filtered. A law of one's own is a Python file that defines LAW, named
by a scenario's controller.law_file (law_from_file).
"""

import hashlib
import importlib.util
import sys
from pathlib import Path

from drake_vs.core.law import FILTER_PREFIX, KNOWN, Law, View, find_law, with_safety_filter
from drake_vs.core.laws import ibvs, partitioned, pbvs, switching, two_half_d, vpc

REGISTERED = (
    switching.LAW,
    pbvs.LAW,
    ibvs.LAW,
    with_safety_filter("cbf", pbvs.LAW),
    with_safety_filter("cbf_ibvs", ibvs.LAW),
    two_half_d.LAW,
    partitioned.LAW,
    vpc.LAW,
)
LAWS: dict[str, Law] = {law.name: law for law in REGISTERED}  # in the order sweeps and reports list them
KNOWN.update(LAWS)
_OWN: dict[str, Law] = {}  # the laws of one's own loaded in this process, by file


def law_from_file(path: str) -> Law:
    """The LAW that a Python file of one's own defines, loaded once per process; raises
    ValueError naming the problem (the file's own errors included)."""
    key = str(Path(path).resolve())
    if key in _OWN:
        return _OWN[key]
    if Path(key).suffix != ".py" or not Path(key).is_file():
        raise ValueError(f"{path} is not a Python file (.py)")
    name = "drake_vs_own_law_" + hashlib.sha256(key.encode()).hexdigest()[:12]
    try:
        spec = importlib.util.spec_from_file_location(name, key)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # for the dataclasses and kernels it defines
        spec.loader.exec_module(module)
    except Exception as e:  # a file of one's own may fail in any way; each is told in a line
        sys.modules.pop(name, None)
        said = str(e).strip().splitlines()
        raise ValueError(f"{path}: {type(e).__name__}{': ' + said[0] if said else ''}") from None
    law = getattr(module, "LAW", None)
    if not isinstance(law, Law):
        raise ValueError(f"{path} defines no LAW (a drake_vs.core.laws.Law)")
    if not law.name.isidentifier() or law.name.startswith(FILTER_PREFIX):
        raise ValueError(f"{path}: its law's name must be an identifier not starting {FILTER_PREFIX}, got {law.name!r}")
    if find_law(law.name) is not None and KNOWN.get(law.name) is not law:
        raise ValueError(f"{path}: its law's name {law.name!r} is taken; give it another")
    _OWN[key] = KNOWN[law.name] = law
    return law


class LawNames(tuple):
    """The registered names (in order), which contain cbf_NAME too for any law NAME
    (find_law): what a scenario, a sweep and the command line accept."""

    def __contains__(self, name) -> bool:
        return isinstance(name, str) and find_law(name) is not None


NAMES = LawNames(LAWS)


def law_order(name: str) -> int:
    """Where a law comes in tables: registration order, other filtered laws after."""
    return list(LAWS).index(name) if name in LAWS else len(LAWS)


__all__ = ["LAWS", "NAMES", "Law", "View", "find_law", "law_from_file", "law_order", "with_safety_filter"]
