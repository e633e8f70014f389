"""Stand-ins per row or run: a compact marker per stand-in (``S1``, ``S2``, ...) with its legend, and the
end-of-command listing of ``evaltool run``, ``ablate`` and ``replay``.

A stand-in is what in a run is not the real component (a policy's ``stand_ins``, recorded in the run
manifest): a reader must see which row used which, not one list pooled over a table.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


class StandInLegend:
    """Markers for the distinct stand-ins of a table's rows, in order of first appearance."""

    def __init__(self, per_row: Iterable[Sequence[str]]):
        self.markers: dict[str, str] = {}
        for stand_ins in per_row:
            for s in stand_ins:
                self.markers.setdefault(s, f"S{len(self.markers) + 1}")

    def marks(self, stand_ins: Sequence[str]) -> str:
        """The row's markers, comma-separated in legend order ("none" for a row without stand-ins)."""
        own = set(stand_ins)
        return ",".join(m for s, m in self.markers.items() if s in own) or "none"

    def lines(self) -> list[str]:
        """``S1: text`` per stand-in."""
        return [f"{m}: {s}" for s, m in self.markers.items()]

    def __bool__(self) -> bool:
        return bool(self.markers)


def stand_in_lines(groups: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    """The stand-ins of each named run or strategy, for the end of a command's stdout."""
    lines = []
    for name, stand_ins in groups:
        head = f"stand-ins{f' of {name}' if name else ''}:"
        lines += [f"{head} none (every component is the real one)"] if not stand_ins else [head] + [f"  - {s}" for s in stand_ins]
    return lines
