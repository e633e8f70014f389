"""Geodesic distances on a navigable map: Dijkstra over the grid graph (scipy.sparse.csgraph).

Nodes are navigable cells; edges join a cell to its 8 neighbours (cost 1 and sqrt(2) cells) and, with
the default ``connectivity=16``, also to its 8 knight-move neighbours (cost sqrt(5)). An edge exists
only where every cell its segment crosses is navigable, so no path cuts a corner through an obstacle.
The worst-case overestimate of a straight segment is 8.2 % with 8 neighbours and 2.8 % with 16.

A query point is joined by straight plane legs to the navigable cells around its own cell (or around
the nearest navigable cell, for a point off the map) and the shortest total wins, so a point anywhere
in a cell gets its distance without a snapping bias; the goal is snapped to the nearest navigable
cell centre and that leg (at most half a cell diagonal on navigable ground) is added. Distance fields are
cached per goal cell on the map (least recently used, :data:`FIELD_CACHE_SIZE` fields).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from evaltool.data.pose import habitat_to_plane
from evaltool.errors import SimulationError
from evaltool.sim.navigable import NavigableMap

#: distance fields kept per navigable map
FIELD_CACHE_SIZE = 64

# (d_row, d_col, cells the segment crosses besides its ends)
_KING = [(0, 1, ()), (1, 0, ()), (1, 1, ((1, 0), (0, 1))), (1, -1, ((1, 0), (0, -1)))]
_KNIGHT = [
    (1, 2, ((0, 1), (1, 1))),
    (2, 1, ((1, 0), (1, 1))),
    (1, -2, ((0, -1), (1, -1))),
    (2, -1, ((1, 0), (1, -1))),
]


def _graph(navmap: NavigableMap):
    """(csr graph in cells, node index per cell (-1 off), cell of each node), cached on the map."""
    cached = navmap._cache.get("graph")
    if cached is not None:
        return cached
    from scipy.sparse import csr_matrix

    nav = navmap.grid
    rows, cols = nav.shape
    node = np.full(nav.shape, -1, dtype=np.int64)
    cells = np.argwhere(nav)
    node[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    padded = np.pad(nav, 2)

    def shifted(dr, dc):
        return padded[2 + dr : 2 + dr + rows, 2 + dc : 2 + dc + cols]

    src, dst, weight = [], [], []
    offsets = _KING + (_KNIGHT if navmap.config.connectivity == 16 else [])
    for dr, dc, crossed in offsets:
        ok = nav & shifted(dr, dc)
        for cr, cc in crossed:
            ok &= shifted(cr, cc)
        r, c = np.nonzero(ok)
        src.append(node[r, c])
        dst.append(node[r + dr, c + dc])
        weight.append(np.full(len(r), np.hypot(dr, dc)))
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(weight)
    n = len(cells)
    graph = csr_matrix((np.concatenate([w, w]), (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n))
    navmap._cache["graph"] = (graph, node, cells)
    return navmap._cache["graph"]


def _goal_cell(navmap: NavigableMap, goal_habitat) -> tuple[int, int]:
    cell = navmap.nearest_cells(np.asarray(goal_habitat, dtype=float).reshape(3))
    return int(cell[0]), int(cell[1])


def _solve(navmap: NavigableMap, goal_cell: tuple[int, int]):
    """(field in metres (rows, cols), predecessor node per node) from a goal cell, cached (LRU)."""
    fields = navmap._cache.setdefault("fields", OrderedDict())
    if goal_cell in fields:
        fields.move_to_end(goal_cell)
        return fields[goal_cell]
    from scipy.sparse.csgraph import dijkstra

    graph, node, cells = _graph(navmap)
    dist, pred = dijkstra(graph, directed=True, indices=int(node[goal_cell]), return_predecessors=True)
    field = np.full(navmap.grid.shape, np.inf)
    field[cells[:, 0], cells[:, 1]] = dist * navmap.frame.resolution
    fields[goal_cell] = (field, pred.astype(np.int32))
    while len(fields) > FIELD_CACHE_SIZE:
        fields.popitem(last=False)
    return fields[goal_cell]


def distance_field(navmap: NavigableMap, goal_habitat) -> np.ndarray:
    """(rows, cols) float64 geodesic distance (m) from the centre of the goal's (snapped) cell; inf
    on cells it cannot reach and on non-navigable cells. The array is cached: do not modify it."""
    return _solve(navmap, _goal_cell(navmap, goal_habitat))[0]


def _leg(navmap: NavigableMap, points, cells) -> np.ndarray:
    centres = navmap.frame.to_plane(cells)
    return np.linalg.norm(habitat_to_plane(points) - centres, axis=-1)


_NEIGHBOURS = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])


def _field_at(navmap: NavigableMap, field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) field value at points: the point joins the navigable cells around its nearest navigable
    cell (3 x 3) by straight legs, and the shortest total wins."""
    cells = navmap.nearest_cells(points)[:, None, :] + _NEIGHBOURS[None]  # (N, 9, 2)
    rows, cols = navmap.clip_cells(cells)
    legs = _leg(navmap, points[:, None, :], np.stack([rows, cols], axis=-1))
    return np.min(field[rows, cols] + legs, axis=1)


def distances_to_goal(navmap: NavigableMap, points_habitat, goal_habitat) -> np.ndarray:
    """(N,) geodesic distance (m) from each point to the goal: the point's legs to the cells around
    it (see module doc), the field, and the goal's leg to its cell centre."""
    points = np.asarray(points_habitat, dtype=float).reshape(-1, 3)
    goal = np.asarray(goal_habitat, dtype=float).reshape(3)
    field = distance_field(navmap, goal)
    goal_leg = float(_leg(navmap, goal, np.asarray(_goal_cell(navmap, goal))))
    return _field_at(navmap, field, points) + goal_leg


def geodesic_distance(navmap: NavigableMap, a, b) -> float:
    """Geodesic distance (m) between Habitat points ``a`` and ``b`` (inf when unreachable)."""
    return float(distances_to_goal(navmap, a, b)[0])


def shortest_path(navmap: NavigableMap, start_habitat, goal_habitat) -> np.ndarray:
    """(N, 3) Habitat points from ``start`` to ``goal``: the two points themselves at the ends and the
    grid path's corner cells (floor height) between; :class:`SimulationError` when unreachable."""
    start = np.asarray(start_habitat, dtype=float).reshape(3)
    goal = np.asarray(goal_habitat, dtype=float).reshape(3)
    goal_cell = _goal_cell(navmap, goal)
    field, pred = _solve(navmap, goal_cell)
    _, node, cells = _graph(navmap)
    s = navmap.nearest_cells(start)
    if not np.isfinite(field[s[0], s[1]]):
        raise SimulationError(
            f"goal {np.round(goal, 3).tolist()} is unreachable from {np.round(start, 3).tolist()}",
            path=navmap.scene_id,
        )
    chain = [int(node[s[0], s[1]])]
    goal_node = int(node[goal_cell])
    while chain[-1] != goal_node:  # walks the path (its length in cells), not the grid
        chain.append(int(pred[chain[-1]]))
    corners = _corners(cells[np.array(chain)])
    inner = navmap.cell_centers(corners)
    return np.concatenate([start[None], inner, goal[None]])


def _corners(path_cells: np.ndarray) -> np.ndarray:
    """The cells where the path changes direction (ends included)."""
    if len(path_cells) <= 2:
        return path_cells
    step = np.diff(path_cells, axis=0)
    turn = np.any(step[1:] != step[:-1], axis=1)
    keep = np.concatenate([[True], turn, [True]])
    return path_cells[keep]
