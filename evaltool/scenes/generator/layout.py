"""Apartment floor plans: a rectangular footprint split into rooms (a squarified treemap), doors
between adjacent rooms along a random spanning tree (plus an occasional loop).

Everything is in plane coordinates (``u`` = X2, ``v`` = Y2, metres; :mod:`evaltool.data.pose`);
rooms are axis-aligned rectangles whose edges are wall centre lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.errors import SceneError
from evaltool.scenes.generator.catalogue import ROOM_AREAS
from evaltool.scenes.semantic import unique_room_names

CORE_ROOMS = ("living room", "kitchen", "bedroom", "bathroom")
EXTRA_ROOMS = ("hallway", "office", "dining room", "bedroom")


@dataclass(frozen=True)
class LayoutConfig:
    """Floor-plan parameters.

    Attributes:
        min_rooms, max_rooms: room count range (inclusive).
        door_width: (min, max) door opening width (m).
        door_margin: least distance (m) from a door to the end of its shared wall.
        min_room_side: least side of a room (m).
        extra_door_prob: chance (0-1) of one door beyond the spanning tree (a loop).
        grid: coordinates snap to this step (m).
        max_attempts: layouts tried before giving up.
    """

    min_rooms: int = 3
    max_rooms: int = 7
    door_width: tuple[float, float] = (0.9, 1.2)
    door_margin: float = 0.35
    min_room_side: float = 2.2
    extra_door_prob: float = 0.3
    grid: float = 0.05
    max_attempts: int = 200


@dataclass(frozen=True)
class Room:
    """``name`` is unique (``bedroom``, ``bedroom 2``); ``rect`` = (u0, v0, u1, v1) wall centre lines."""

    name: str
    type: str
    rect: tuple[float, float, float, float]


@dataclass(frozen=True)
class Door:
    """An opening in the wall between rooms ``a`` and ``b``.

    ``axis`` names the coordinate that is constant along the wall (``"u"``: the wall is the line
    u = ``coord``); the opening spans [``lo``, ``hi``] along the other coordinate.
    """

    a: str
    b: str
    axis: str
    coord: float
    lo: float
    hi: float

    @property
    def width(self) -> float:
        return self.hi - self.lo


@dataclass(frozen=True)
class Layout:
    rooms: tuple[Room, ...]
    doors: tuple[Door, ...]
    footprint: tuple[float, float, float, float]

    def room(self, name: str) -> Room:
        return next(r for r in self.rooms if r.name == name)


def _snap(x: float, grid: float) -> float:
    return round(round(x / grid) * grid, 6)


def _treemap(rect, items, grid) -> list[tuple[str, tuple[float, float, float, float]]]:
    if len(items) == 1:
        return [(items[0][0], rect)]
    areas = np.array([a for _, a in items])
    cum = np.cumsum(areas)[:-1]
    k = int(np.argmin(np.abs(cum - areas.sum() / 2.0))) + 1
    frac = float(cum[k - 1] / areas.sum())
    u0, v0, u1, v1 = rect
    if (u1 - u0) >= (v1 - v0):
        cut = _snap(u0 + frac * (u1 - u0), grid)
        first, second = (u0, v0, cut, v1), (cut, v0, u1, v1)
    else:
        cut = _snap(v0 + frac * (v1 - v0), grid)
        first, second = (u0, v0, u1, cut), (u0, cut, u1, v1)
    return _treemap(first, items[:k], grid) + _treemap(second, items[k:], grid)


def _shared_wall(r1: Room, r2: Room):
    """(axis, coord, lo, hi) of the wall two rooms share, or None."""
    a, b = r1.rect, r2.rect
    for axis, (lo_i, hi_i, olo_i, ohi_i) in (("u", (0, 2, 1, 3)), ("v", (1, 3, 0, 2))):
        for c1, c2 in ((a[hi_i], b[lo_i]), (a[lo_i], b[hi_i])):
            if abs(c1 - c2) < 1e-6:
                lo, hi = max(a[olo_i], b[olo_i]), min(a[ohi_i], b[ohi_i])
                if hi > lo:
                    return axis, c1, lo, hi
    return None


def _room_types(rng: np.random.Generator, n: int) -> list[str]:
    types = list(CORE_ROOMS[: min(n, len(CORE_ROOMS))])
    extras = list(EXTRA_ROOMS)
    rng.shuffle(extras)
    types += extras[: n - len(types)]
    return types


def _doors(rng, rooms: list[Room], cfg: LayoutConfig) -> list[Door] | None:
    need = cfg.door_width[1] + 2 * cfg.door_margin
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            w = _shared_wall(rooms[i], rooms[j])
            if w is not None and w[3] - w[2] >= need:
                edges.append((i, j, w))
    in_tree = {next(i for i, r in enumerate(rooms) if r.type == "living room")}
    chosen: list[tuple[int, int, tuple]] = []
    while len(in_tree) < len(rooms):
        frontier = [e for e in edges if (e[0] in in_tree) != (e[1] in in_tree)]
        if not frontier:
            return None
        # a bathroom is a dead end: never pass through one when another way exists
        through_bath = [e for e in frontier if rooms[e[0] if e[0] in in_tree else e[1]].type == "bathroom"]
        pool = [e for e in frontier if e not in through_bath] or frontier
        e = pool[int(rng.integers(len(pool)))]
        chosen.append(e)
        in_tree.update((e[0], e[1]))
    rest = [e for e in edges if e not in chosen and "bathroom" not in (rooms[e[0]].type, rooms[e[1]].type)]
    if rest and rng.random() < cfg.extra_door_prob:
        chosen.append(rest[int(rng.integers(len(rest)))])
    doors = []
    for i, j, (axis, coord, lo, hi) in chosen:
        width = round(float(rng.uniform(*cfg.door_width)), 2)
        start = round(float(rng.uniform(lo + cfg.door_margin, hi - cfg.door_margin - width)), 2)
        doors.append(Door(rooms[i].name, rooms[j].name, axis, coord, start, round(start + width, 6)))
    return doors


def layout_apartment(rng: np.random.Generator, cfg: LayoutConfig = LayoutConfig()) -> Layout:
    """A connected floor plan with ``cfg.min_rooms``..``cfg.max_rooms`` rooms, centred on the origin.

    Raises:
        SceneError: no valid layout within ``cfg.max_attempts`` (only for extreme configs).
    """
    n = int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1))
    types = _room_types(rng, n)
    names = unique_room_names(types)
    for _ in range(cfg.max_attempts):
        areas = [float(rng.uniform(*ROOM_AREAS[t])) for t in types]
        order = rng.permutation(n)
        total = sum(areas)
        aspect = float(rng.uniform(1.0, 1.6))
        w = _snap(np.sqrt(total * aspect), cfg.grid)
        d = _snap(total / w, cfg.grid)
        rect = (_snap(-w / 2, cfg.grid), _snap(-d / 2, cfg.grid), _snap(w / 2, cfg.grid), _snap(d / 2, cfg.grid))
        leaves = _treemap(rect, [(names[i], areas[i]) for i in order], cfg.grid)
        if min(min(r[2] - r[0], r[3] - r[1]) for _, r in leaves) < cfg.min_room_side:
            continue
        by_name = dict(leaves)
        rooms = [Room(names[i], types[i], by_name[names[i]]) for i in range(n)]
        doors = _doors(rng, rooms, cfg)
        if doors is None:
            continue
        return Layout(rooms=tuple(rooms), doors=tuple(doors), footprint=rect)
    raise SceneError(f"no connected apartment layout with {n} rooms in {cfg.max_attempts} attempts")
