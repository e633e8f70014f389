"""Furniture placement in one room: sample poses by the catalogue's rules, refuse collisions, keep
every door reachable from every other (a coarse free-space check of the room), honour parents.

Poses are in plane coordinates (u = X2, v = Y2) with a heading ``theta`` (multiples of 90 degrees,
so footprints stay axis-aligned): heading theta faces (cos theta, sin theta) in the plane, the
object's local -z. A local offset (x, z) in an object's frame lies at plane offset
``(x sin theta - z cos theta, -x cos theta - z sin theta)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaltool.scenes.generator.catalogue import CATALOGUE, COLORS, FurnitureSpec
from evaltool.scenes.generator.layout import Door, Room
from evaltool.scenes.generator.shapes import SHAPES, local_bounds

_SIDES = {"u0": 0.0, "u1": math.pi, "v0": math.pi / 2, "v1": -math.pi / 2}


@dataclass(frozen=True)
class PlacementConfig:
    """Placement parameters.

    Attributes:
        wall_thickness: wall thickness (m); furniture stands ``wall_gap`` m off the wall face.
        wall_gap: gap (m) between a wall and the furniture against it.
        wall_height: room height (m); nothing may reach above it.
        door_clearance: depth (m) kept free on both sides of every door.
        passage_clearance: free margin (m) kept around floor furniture when checking that the doors
            stay connected (about an agent radius plus slack).
        check_cell: cell size (m) of the connectivity check.
        attempts: poses tried per instance before giving up on it.
        jitter: colour jitter (per channel, 0-255) around the palette colour.
    """

    wall_thickness: float = 0.1
    wall_gap: float = 0.02
    wall_height: float = 2.5
    door_clearance: float = 0.9
    passage_clearance: float = 0.3
    check_cell: float = 0.1
    attempts: int = 40
    jitter: int = 8


@dataclass(frozen=True)
class Placed:
    """A placed instance: footprint ``rect`` (u0, v0, u1, v1), heights ``y0``..``y1`` (m)."""

    category: str
    spec: FurnitureSpec
    size: tuple[float, float, float]  # width, depth, height (m)
    u: float
    v: float
    theta: float
    elevation: float
    color: tuple[int, int, int]
    room: str
    rect: tuple[float, float, float, float]
    y0: float
    y1: float
    parent: int | None = None  # index of the parent in the room's list

    @property
    def blocks_floor(self) -> bool:
        return self.spec.placement not in ("rug", "mounted") and not self.spec.placement.startswith("on:")


def _wrap(theta: float) -> float:
    t = math.remainder(theta, 2 * math.pi)
    return math.pi if abs(t + math.pi) < 1e-9 else t


def local_to_plane(u: float, v: float, theta: float, x: float, z: float) -> tuple[float, float]:
    s, c = math.sin(theta), math.cos(theta)
    return u + x * s - z * c, v - x * c - z * s


def _rect(u, v, theta, w, d) -> tuple[float, float, float, float]:
    hu, hv = (d / 2, w / 2) if abs(math.sin(theta)) < 0.5 else (w / 2, d / 2)
    return (u - hu, v - hv, u + hu, v + hv)


def _overlap(a, b, margin=0.0) -> bool:
    return a[0] < b[2] - margin and b[0] < a[2] - margin and a[1] < b[3] - margin and b[1] < a[3] - margin


def door_zones(room: Room, doors: list[Door], depth: float) -> list[tuple[float, float, float, float]]:
    """Plane rectangles kept free in front of each door of ``room`` (0.15 m wider than the door)."""
    u0, v0, u1, v1 = room.rect
    zones = []
    for d in doors:
        if room.name not in (d.a, d.b):
            continue
        lo, hi = d.lo - 0.15, d.hi + 0.15
        if d.axis == "u":
            zones.append((d.coord, lo, d.coord + depth, hi) if abs(d.coord - u0) < 1e-6 else (d.coord - depth, lo, d.coord, hi))
        else:
            zones.append((lo, d.coord, hi, d.coord + depth) if abs(d.coord - v0) < 1e-6 else (lo, d.coord - depth, hi, d.coord))
    return zones


class RoomPlacer:
    """Places the furniture of one room (no state shared between rooms)."""

    def __init__(self, rng: np.random.Generator, room: Room, doors: list[Door], cfg: PlacementConfig):
        self.rng, self.room, self.cfg = rng, room, cfg
        t2 = cfg.wall_thickness / 2
        u0, v0, u1, v1 = room.rect
        self.inner = (u0 + t2, v0 + t2, u1 - t2, v1 - t2)
        self.zones = door_zones(room, doors, cfg.door_clearance)
        self.access = [((z[0] + z[2]) / 2, (z[1] + z[3]) / 2) for z in self.zones]
        self.placed: list[Placed] = []

    # --- sampling ---------------------------------------------------------------------------
    def _size(self, spec: FurnitureSpec) -> tuple[float, float, float]:
        w = round(float(self.rng.uniform(*spec.width)), 3)
        d = w if spec.square else round(float(self.rng.uniform(*spec.depth)), 3)
        h = round(float(self.rng.uniform(*spec.height)), 3)
        return w, d, h

    def _color(self, spec: FurnitureSpec) -> tuple[int, int, int]:
        base = np.array(COLORS[spec.colors[int(self.rng.integers(len(spec.colors)))]])
        c = np.clip(base + self.rng.integers(-self.cfg.jitter, self.cfg.jitter + 1, size=3), 0, 255)
        return (int(c[0]), int(c[1]), int(c[2]))

    def _against_wall(self, w: float, d: float, corner: bool) -> tuple[float, float, float]:
        side = list(_SIDES)[int(self.rng.integers(4))]
        theta = _SIDES[side]
        iu0, iv0, iu1, iv1 = self.inner
        off = self.cfg.wall_gap + d / 2
        lo, hi = (iv0, iv1) if side in ("u0", "u1") else (iu0, iu1)
        lo, hi = lo + self.cfg.wall_gap + w / 2, hi - self.cfg.wall_gap - w / 2
        if hi < lo:
            return math.nan, math.nan, theta
        along = (lo if self.rng.random() < 0.5 else hi) if corner else float(self.rng.uniform(lo, hi))
        if side == "u0":
            return iu0 + off, along, theta
        if side == "u1":
            return iu1 - off, along, theta
        if side == "v0":
            return along, iv0 + off, theta
        return along, iv1 - off, theta

    def _candidate(self, spec: FurnitureSpec, size):
        """One pose (u, v, theta, elevation, parent index) for a spec, or None."""
        w, d, h = size
        kind, _, parent_cat = spec.placement.partition(":")
        if kind in ("wall", "corner", "mounted"):
            u, v, theta = self._against_wall(w, d, corner=kind == "corner")
            elev = float(self.rng.uniform(*spec.elevation)) if kind == "mounted" else 0.0
            return u, v, theta, elev, None
        if kind in ("centre", "rug"):
            iu0, iv0, iu1, iv1 = self.inner
            cu, cv = (iu0 + iu1) / 2, (iv0 + iv1) / 2
            ju, jv = 0.15 * (iu1 - iu0), 0.15 * (iv1 - iv0)
            theta = _SIDES[list(_SIDES)[int(self.rng.integers(4))]]
            return cu + float(self.rng.uniform(-ju, ju)), cv + float(self.rng.uniform(-jv, jv)), theta, 0.0, None
        parents = [i for i, p in enumerate(self.placed) if p.category == parent_cat]
        if not parents:
            return None
        pi = parents[int(self.rng.integers(len(parents)))]
        p = self.placed[pi]
        pw, pd, ph = p.size
        if kind == "on":
            return p.u, p.v, p.theta, p.y1, pi
        if kind == "beside":
            x = (1 if self.rng.random() < 0.5 else -1) * (pw / 2 + w / 2 + 0.05)
            u, v = local_to_plane(p.u, p.v, p.theta, x, pd / 2 - d / 2)
            return u, v, p.theta, 0.0, pi
        if kind == "front":
            x = float(self.rng.uniform(-(pw - w) / 2, (pw - w) / 2)) if pw > w else 0.0
            u, v = local_to_plane(p.u, p.v, p.theta, x, -(pd / 2 + d / 2 - 0.15))
            return u, v, _wrap(p.theta + math.pi), 0.0, pi
        if kind == "around":
            slots = []
            n_side = max(1, int(pw // 0.6))
            for x in np.linspace(-(pw / 2) + pw / (2 * n_side), pw / 2 - pw / (2 * n_side), n_side):
                slots.append((float(x), pd / 2 + d / 2 - 0.12, p.theta))
                slots.append((float(x), -(pd / 2 + d / 2 - 0.12), p.theta + math.pi))
            slots.append((pw / 2 + d / 2 - 0.12, 0.0, p.theta + math.pi / 2))
            slots.append((-(pw / 2 + d / 2 - 0.12), 0.0, p.theta - math.pi / 2))
            x, z, theta = slots[int(self.rng.integers(len(slots)))]
            u, v = local_to_plane(p.u, p.v, p.theta, x, z)
            return u, v, _wrap(theta), 0.0, pi
        raise ValueError(f"unknown placement {spec.placement!r} of {spec.category!r}")

    # --- checks -----------------------------------------------------------------------------
    def _fits(self, cand: Placed) -> bool:
        iu0, iv0, iu1, iv1 = self.inner
        r = cand.rect
        if r[0] < iu0 - 1e-6 or r[1] < iv0 - 1e-6 or r[2] > iu1 + 1e-6 or r[3] > iv1 + 1e-6:
            return False
        if cand.y1 > self.cfg.wall_height - 0.05:
            return False
        if cand.spec.placement != "rug" and any(_overlap(r, z) for z in self.zones):
            return False
        for i, other in enumerate(self.placed):
            if i == cand.parent:
                continue
            if (cand.spec.placement == "rug") != (other.spec.placement == "rug"):
                continue
            if cand.y0 < other.y1 and other.y0 < cand.y1 and _overlap(r, other.rect, margin=-0.03):
                return False
        return True

    def _doors_connected(self, extra: Placed) -> bool:
        if not extra.blocks_floor or not self.access:
            return True
        import cv2

        cell = self.cfg.check_cell
        iu0, iv0, iu1, iv1 = self.inner
        cols, rows = int(math.ceil((iu1 - iu0) / cell)), int(math.ceil((iv1 - iv0) / cell))
        free = np.ones((rows, cols), dtype=np.uint8)
        m = self.cfg.passage_clearance
        for p in [*self.placed, extra]:
            if not p.blocks_floor:
                continue
            c0 = max(int((p.rect[0] - m - iu0) / cell), 0)
            c1 = min(int(math.ceil((p.rect[2] + m - iu0) / cell)), cols)
            r0 = max(int((p.rect[1] - m - iv0) / cell), 0)
            r1 = min(int(math.ceil((p.rect[3] + m - iv0) / cell)), rows)
            free[r0:r1, c0:c1] = 0
        _, labels = cv2.connectedComponents(free, connectivity=4)
        ids = set()
        for au, av in self.access:
            c = min(max(int((au - iu0) / cell), 0), cols - 1)
            r = min(max(int((av - iv0) / cell), 0), rows - 1)
            if not free[r, c]:
                return False
            ids.add(int(labels[r, c]))
        # the room's own free space must also be reachable from its doors, not only the doorways
        return len(ids) == 1 and int((labels == next(iter(ids))).sum()) >= 0.3 * free.size

    # --- driver -----------------------------------------------------------------------------
    def place(self, category: str) -> bool:
        spec = CATALOGUE[category]
        for _ in range(self.cfg.attempts):
            size = self._size(spec)
            cand = self._candidate(spec, size)
            if cand is None:
                return False
            u, v, theta, elev, parent = cand
            if math.isnan(u):
                continue
            w, d, h = size
            if spec.placement.startswith("on:"):
                pw, pd, _ = self.placed[parent].size
                w, d = min(w, pw - 0.05), min(d, pd)
                size = (round(w, 3), round(d, 3), h)
            top = float(local_bounds(SHAPES.get(spec.shape)(w, d, h))[1][1])  # e.g. a bed's headboard
            placed = Placed(
                category, spec, size, u, v, theta, elev, self._color(spec), self.room.name,
                _rect(u, v, theta, w, d), elev, elev + top, parent,
            )
            if self._fits(placed) and self._doors_connected(placed):
                self.placed.append(placed)
                return True
        return False
