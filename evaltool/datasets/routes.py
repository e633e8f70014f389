"""Routes of generated episodes: a goal next to an object, a start in the split's geodesic range,
and optional via landmarks on a short detour, all on the simulator's navigable map.

Every distance is a geodesic of :mod:`evaltool.sim.geodesic` (Dijkstra on the navigable grid).
A candidate that cannot be built returns a :class:`Rejection` whose reason the build report counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.pose import habitat_to_plane
from evaltool.scenes.scene import Scene, SceneObject
from evaltool.sim.geodesic import distance_field
from evaltool.sim.navigable import NavigableMap


@dataclass(frozen=True)
class RouteConfig:
    """Route sampling.

    Attributes:
        approach_max_offset: a landmark is usable when a navigable cell lies within this plane
            distance (m) of its footprint (the goal / via point is that cell).
        via_max_detour: a via route may be at most this factor longer than the start-goal geodesic.
        min_start_goal_plane: least straight-line distance (m) between start and goal.
    """

    approach_max_offset: float = 0.8
    via_max_detour: float = 1.8
    min_start_goal_plane: float = 2.0


@dataclass(frozen=True)
class Rejection:
    """Why a candidate episode was dropped (a short, countable reason)."""

    reason: str


@dataclass(frozen=True)
class Route:
    """A sampled route (Habitat points at floor height).

    Attributes:
        start: (3,) start position.
        heading: start heading (rad, Habitat convention).
        goal_object: the object the agent stops next to.
        goal: (3,) goal position (the goal object's approach point).
        via: object ids the route passes through, in order.
        waypoints: approach points of the via objects, then the goal.
        geodesic: start-to-goal geodesic distance (m).
        length: geodesic length through the waypoints (m).
    """

    start: np.ndarray
    heading: float
    goal_object: int
    goal: np.ndarray
    via: tuple[int, ...]
    waypoints: tuple[np.ndarray, ...]
    geodesic: float
    length: float


def footprint_distance(obj: SceneObject, plane_points: np.ndarray) -> np.ndarray:
    """(N,) plane distance (m) from points to an object's box footprint (0 inside)."""
    p = np.asarray(plane_points, dtype=float).reshape(-1, 2)
    centre = habitat_to_plane(obj.center)
    # box axes in the plane: the rotation's columns, (x, y, z) Habitat -> plane (-z, -x)
    R = np.asarray(obj.rotation, dtype=float)
    ax = np.stack([habitat_to_plane(R[:, 0]), habitat_to_plane(R[:, 2])], axis=1)  # (2, 2): plane coords of x, z axes
    half = np.array([obj.extents[0], obj.extents[2]]) / 2.0
    local = (p - centre) @ ax
    return np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=1)


def approach_points(scene: Scene, navmap: NavigableMap, cfg: RouteConfig) -> dict[int, np.ndarray]:
    """Object id -> the navigable cell centre nearest to it, for objects with one close enough."""
    out: dict[int, np.ndarray] = {}
    for oid, obj in scene.objects.items():
        floor_point = np.array([obj.center[0], navmap.floor_height, obj.center[2]])
        p = navmap.snap(floor_point)
        if not bool(navmap.is_navigable(p)):
            continue
        if float(footprint_distance(obj, habitat_to_plane(p)[None])[0]) <= cfg.approach_max_offset:
            out[oid] = p
    return out


def sample_route(
    scene: Scene,
    navmap: NavigableMap,
    approach: dict[int, np.ndarray],
    rng: np.random.Generator,
    *,
    geodesic_range: tuple[float, float],
    via_count: int,
    turn_angle: float,
    cfg: RouteConfig,
) -> Route | Rejection:
    """One candidate route (or the reason it failed)."""
    if not approach:
        return Rejection("no object reachable")
    ids = sorted(approach)
    goal_id = ids[int(rng.integers(len(ids)))]
    goal = approach[goal_id]
    field = distance_field(navmap, goal)
    lo, hi = geodesic_range
    cells = np.argwhere((field >= lo) & (field <= hi))
    if len(cells) == 0:
        return Rejection("no start in geodesic range")
    cells = cells[np.linalg.norm(navmap.frame.to_plane(cells) - habitat_to_plane(goal), axis=1) >= cfg.min_start_goal_plane]
    if len(cells) == 0:
        return Rejection("no start in geodesic range")
    cell = cells[int(rng.integers(len(cells)))]
    start = navmap.cell_centers(cell)
    geodesic = float(field[cell[0], cell[1]])
    via: list[int] = []
    if via_count:
        here_field = distance_field(navmap, start)  # symmetric grid graph: distance from the start
        options = []
        for oid in ids:
            if oid == goal_id:
                continue
            c = navmap.nearest_cells(approach[oid])
            d1, d2 = float(here_field[c[0], c[1]]), float(field[c[0], c[1]])
            if np.isfinite(d1 + d2) and d1 + d2 <= cfg.via_max_detour * geodesic and min(d1, d2) > 1.5:
                options.append((d1, oid))
        if len(options) < via_count:
            return Rejection("no via landmark on a short detour")
        picks = rng.choice(len(options), size=via_count, replace=False)
        via = [oid for _, oid in sorted(options[int(i)] for i in picks)]
    waypoints = tuple([approach[v] for v in via] + [goal])
    length, prev = 0.0, start
    for w in waypoints:
        c = navmap.nearest_cells(prev)
        length += float(distance_field(navmap, w)[c[0], c[1]])
        prev = w
    steps = int(round(2 * np.pi / turn_angle))
    heading = float(np.remainder(rng.integers(steps) * turn_angle + np.pi, 2 * np.pi) - np.pi)
    return Route(start, heading, goal_id, goal, tuple(via), waypoints, geodesic, length)
