"""A* on a passable grid (8-connected, octile heuristic), reachability and nearest-cell helpers.

The search runs on flat indices of a grid padded with one impassable border (no bounds checks),
with a binary heap; reachability is checked first with OpenCV connected components, so an
unreachable goal costs one labelling pass instead of a full search. Diagonal steps may not cut an
obstacle corner (both orthogonal neighbours must be passable).
"""

from __future__ import annotations

import heapq
import math

import cv2
import numpy as np

SQRT2 = math.sqrt(2.0)
#: f is quantised to 1e-6 cell before it keys the heap: sums of sqrt 2 differ from the octile
#: heuristic by float round-off, which otherwise breaks ties at random and floods every equally
#: short path (a 10 x 12 m diagonal expanded 8,300 cells instead of ~250); equal keys then pop the
#: deeper node (larger g) first
QUANT = 1e6


def component_labels(passable: np.ndarray) -> np.ndarray:
    """(H, W) int32 8-connected component labels of the passable cells (0 = impassable)."""
    _, labels = cv2.connectedComponents(passable.astype(np.uint8), connectivity=8)
    return labels


def reachable_from(passable: np.ndarray, cell, labels: np.ndarray | None = None) -> np.ndarray:
    """Bool mask of the passable cells 8-connected to ``cell`` (all False if ``cell`` is not passable)."""
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < passable.shape[0] and 0 <= c < passable.shape[1]) or not passable[r, c]:
        return np.zeros(passable.shape, dtype=bool)
    labels = component_labels(passable) if labels is None else labels
    return labels == labels[r, c]


def nearest_cell(mask: np.ndarray, cell, max_cells: float = np.inf) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (Euclidean) to ``cell``, or ``None`` if none within ``max_cells``."""
    r, c = int(cell[0]), int(cell[1])
    if 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] and mask[r, c]:
        return r, c
    if np.isfinite(max_cells):
        k = int(math.ceil(max_cells))
        r0, c0 = max(r - k, 0), max(c - k, 0)
        sub = mask[r0:r + k + 1, c0:c + k + 1]
    else:
        r0, c0, sub = 0, 0, mask
    rr, cc = np.nonzero(sub)
    if rr.size == 0:
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    i = int(np.argmin(d2))
    if d2[i] > max_cells**2:
        return None
    return int(rr[i] + r0), int(cc[i] + c0)


def astar(passable: np.ndarray, start, goal, labels: np.ndarray | None = None) -> np.ndarray | None:
    """Shortest 8-connected path of cells from ``start`` to ``goal`` (both ``(row, col)``), or ``None``.

    Returns (K, 2) int64 ``(row, col)`` including both ends. Step cost 1 (orthogonal) or sqrt 2
    (diagonal), in cells; the octile heuristic is admissible and consistent, so the path is optimal.
    """
    H, W = passable.shape
    s = (int(start[0]), int(start[1]))
    g = (int(goal[0]), int(goal[1]))
    for p in (s, g):
        if not (0 <= p[0] < H and 0 <= p[1] < W) or not passable[p]:
            return None
    if s == g:
        return np.array([s], dtype=np.int64)
    labels = component_labels(passable) if labels is None else labels
    if labels[s] != labels[g]:
        return None
    Wp = W + 2
    padded = np.zeros((H + 2, Wp), dtype=np.uint8)
    padded[1:-1, 1:-1] = passable
    # plain Python containers: indexing bytes / lists is several times faster than numpy scalars
    free = padded.tobytes()
    size = len(free)
    si = (s[0] + 1) * Wp + s[1] + 1
    gi = (g[0] + 1) * Wp + g[1] + 1
    gr, gc = divmod(gi, Wp)
    orth = (-Wp, Wp, -1, 1)
    diag = ((-Wp - 1, -Wp, -1), (-Wp + 1, -Wp, 1), (Wp - 1, Wp, -1), (Wp + 1, Wp, 1))
    k = SQRT2 - 2.0
    inf = math.inf
    push, pop = heapq.heappush, heapq.heappop

    def h(i: int) -> float:
        r, c = divmod(i, Wp)
        dr, dc = abs(r - gr), abs(c - gc)
        return (dr + dc) + k * min(dr, dc)

    cost = [inf] * size
    parent = [-2] * size  # -2: never reached, -1: the start
    closed = bytearray(size)
    cost[si] = 0.0
    parent[si] = -1
    heap = [(round(h(si) * QUANT), -0.0, si)]
    while heap:
        i = pop(heap)[2]
        if closed[i]:
            continue
        if i == gi:
            break
        closed[i] = 1
        gcur = cost[i]
        nc = gcur + 1.0
        for o in orth:
            j = i + o
            if free[j] and not closed[j] and nc < cost[j]:
                cost[j] = nc
                parent[j] = i
                r, c = divmod(j, Wp)  # h(j), inlined
                dr, dc = abs(r - gr), abs(c - gc)
                push(heap, (round((nc + ((dr + dc) + k * min(dr, dc))) * QUANT), -nc, j))
        nc = gcur + SQRT2
        for o, a, b in diag:
            j = i + o
            if free[j] and free[i + a] and free[i + b] and not closed[j] and nc < cost[j]:
                cost[j] = nc
                parent[j] = i
                r, c = divmod(j, Wp)  # h(j), inlined
                dr, dc = abs(r - gr), abs(c - gc)
                push(heap, (round((nc + ((dr + dc) + k * min(dr, dc))) * QUANT), -nc, j))
    if parent[gi] == -2:
        return None
    chain = []
    i = gi
    while i != -1:
        chain.append(i)
        i = parent[i]
    flat = np.array(chain[::-1], dtype=np.int64)
    return np.stack([flat // Wp - 1, flat % Wp - 1], axis=1)


def path_length_cells(path: np.ndarray) -> float:
    """Length of a cell path in cells (multiply by the resolution for metres)."""
    if len(path) < 2:
        return 0.0
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def line_clear(passable: np.ndarray, a, b) -> bool:
    """Whether every cell sampled along the straight segment a-b (cells) is passable."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = int(np.ceil(np.abs(b - a).max() * 2)) + 2
    t = np.linspace(0.0, 1.0, n)[:, None]
    cells = np.round(a + t * (b - a)).astype(np.int64)
    return bool(passable[cells[:, 0], cells[:, 1]].all())


def simplify_path(passable: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Waypoints of ``path`` (cells) with straight, clear segments between them (string pulling)."""
    if len(path) <= 2:
        return path.copy()
    keep = [0]
    anchor = 0
    j = 1
    while j < len(path):
        if not line_clear(passable, path[anchor], path[j]):
            anchor = j - 1
            keep.append(anchor)
        j += 1
    keep.append(len(path) - 1)
    return path[keep]
