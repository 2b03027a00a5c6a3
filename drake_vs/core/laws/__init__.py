"""The servo laws: one module each, registered here with one line.

A law is a `Law` (core.law): its name, its parameters (`controller.<name>` in a
scenario), its memory and its step. `cbf_NAME` is any registered law NAME through the
CBF safety filter (core.barrier); `cbf` and `cbf_ibvs` are listed beside the others,
`cbf` being PBVS filtered. A law of one's own is a Python file that defines LAW, named
by a scenario's controller.law_file (scenario.own_law).
"""

from drake_vs.core.law import KNOWN, Law, View, find_law, with_safety_filter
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


class LawNames(tuple):
    """The registered names (in order), which contain cbf_NAME too for any law NAME
    (find_law): what a scenario, a sweep and the command line accept."""

    def __contains__(self, name) -> bool:
        return isinstance(name, str) and find_law(name) is not None


NAMES = LawNames(LAWS)


def law_order(name: str) -> int:
    """Where a law comes in tables: registration order, other filtered laws after."""
    return list(LAWS).index(name) if name in LAWS else len(LAWS)


__all__ = ["LAWS", "NAMES", "Law", "View", "find_law", "law_order", "with_safety_filter"]
