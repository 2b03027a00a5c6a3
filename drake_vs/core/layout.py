"""Flat vectors described once: the form a Diagram's ports and discrete state hold a
tick's data in (the estimate, the command, a law's memory).

A `Layout` lists named parts in order, each of `fixed` entries plus `per_point`
entries per point, and generates where each begins: a `Part` (offset and size, both
a + b n for n points), which the compiled kernels read as well (numba takes these
named tuples as constants), so that no offset is written by hand.
"""

from typing import NamedTuple

import numba

from drake_vs.core import CACHE_KERNELS


class Part(NamedTuple):
    """Where a part of a vector lies for n points: from fixed + per_point n, for
    size_fixed + size_per_point n entries."""

    fixed: int
    per_point: int
    size_fixed: int
    size_per_point: int

    def slice(self, n: int) -> slice:
        start = self.fixed + self.per_point * n
        return slice(start, start + self.size_fixed + self.size_per_point * n)


@numba.njit(cache=CACHE_KERNELS)
def span(part: Part, n: int) -> tuple[int, int]:
    """(start, stop) of a part for n points, in a kernel."""
    start = part.fixed + part.per_point * n
    return start, start + part.size_fixed + part.size_per_point * n


class Layout:
    """Named parts in order: each an int (that many entries) or (a, b): a + b n entries
    for n points. layout.NAME is the Part of NAME; size(n) the whole vector's length."""

    def __init__(self, **sizes: int | tuple[int, int]):
        self.parts: dict[str, Part] = {}
        fixed = per_point = 0
        for name, size in sizes.items():
            a, b = (size, 0) if isinstance(size, int) else size
            self.parts[name] = Part(fixed, per_point, a, b)
            fixed, per_point = fixed + a, per_point + b
        self.total = Part(0, 0, fixed, per_point)

    def __getattr__(self, name: str) -> Part:
        try:
            return self.__dict__["parts"][name]
        except KeyError:
            raise AttributeError(name) from None

    def size(self, n: int) -> int:
        return self.total.size_fixed + self.total.size_per_point * n

    def points(self, length: int) -> int:
        """The number of points of a vector of this layout that is `length` long."""
        return (length - self.total.size_fixed) // self.total.size_per_point
