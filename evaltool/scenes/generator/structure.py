"""Walls (with door openings and lintels), floors and ceiling of a floor plan, as plane boxes.

Wall centre lines are the room rectangles' edges; collinear edges merge into one wall; each door cuts
an opening of exactly its width, topped by a lintel from the door height to the ceiling.
"""

from __future__ import annotations

from dataclasses import dataclass

from evaltool.scenes.generator.layout import Layout


@dataclass(frozen=True)
class StructureBox:
    """An axis-aligned slab: plane rectangle ``(u0, v0, u1, v1)`` (m) from height ``y0`` to ``y1`` (m).

    ``kind`` is ``wall``, ``lintel``, ``floor`` or ``ceiling``; ``room`` names a floor's room.
    """

    kind: str
    rect: tuple[float, float, float, float]
    y0: float
    y1: float
    room: str | None = None


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def _cut(pieces: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    out = []
    for a, b in pieces:
        if hi <= a or lo >= b:
            out.append((a, b))
            continue
        if lo > a:
            out.append((a, lo))
        if hi < b:
            out.append((hi, b))
    return out


def build_structure(
    layout: Layout, *, thickness: float, height: float, door_height: float, floor_thickness: float, ceiling: bool
) -> list[StructureBox]:
    """Every structural box of the apartment, in a fixed order (walls by axis and coordinate)."""
    t2 = thickness / 2.0
    lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for r in layout.rooms:
        u0, v0, u1, v1 = r.rect
        for key, span in ((("u", u0), (v0, v1)), (("u", u1), (v0, v1)), (("v", v0), (u0, u1)), (("v", v1), (u0, u1))):
            lines.setdefault((key[0], round(key[1], 6)), []).append(span)
    boxes: list[StructureBox] = []
    for (axis, coord), spans in sorted(lines.items()):
        merged = _merge(spans)
        doors = [d for d in layout.doors if d.axis == axis and abs(d.coord - coord) < 1e-6]
        pieces = merged
        for d in doors:
            pieces = _cut(pieces, d.lo, d.hi)
        door_edges = {round(x, 6) for d in doors for x in (d.lo, d.hi)}
        for a, b in pieces:
            a2 = a if round(a, 6) in door_edges else a - t2
            b2 = b if round(b, 6) in door_edges else b + t2
            rect = (coord - t2, a2, coord + t2, b2) if axis == "u" else (a2, coord - t2, b2, coord + t2)
            boxes.append(StructureBox("wall", rect, 0.0, height))
        for d in doors:
            rect = (coord - t2, d.lo, coord + t2, d.hi) if axis == "u" else (d.lo, coord - t2, d.hi, coord + t2)
            boxes.append(StructureBox("lintel", rect, door_height, height))
    for r in layout.rooms:
        u0, v0, u1, v1 = r.rect
        boxes.append(StructureBox("floor", (u0 - t2, v0 - t2, u1 + t2, v1 + t2), -floor_thickness, 0.0, room=r.name))
    if ceiling:
        u0, v0, u1, v1 = layout.footprint
        boxes.append(StructureBox("ceiling", (u0 - t2, v0 - t2, u1 + t2, v1 + t2), height, height + floor_thickness))
    return boxes
