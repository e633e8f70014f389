"""Moving the agent on the navigable map: straight moves, collisions, sliding.

A move from ``p`` to ``q`` (plane points) is checked by sampling the segment every quarter cell
against the navigable grid. When the segment leaves navigable space:

- without sliding (RxR-CE) the agent stays at ``p``;
- with sliding (R2R-CE) it advances to the last free sample ``p1`` and then moves along the obstacle
  boundary: the remaining displacement loses its component into the obstacle (the boundary normal is
  the gradient of the map's signed distance field at ``p1``) and is followed as far as it stays free.
  This is one collide-and-slide iteration, the grid counterpart of habitat-sim's navmesh
  ``try_step`` (Recast ``moveAlongSurface``).

Either way the step counts as a collision when the agent ends short of ``q``.
"""

from __future__ import annotations

import numpy as np

from evaltool.sim.navigable import NavigableMap

#: collision tolerance (m): an end point closer than this to the target is not a collision
COLLISION_EPS = 1e-6


def segment_samples(length: float, resolution: float) -> int:
    """Samples (past the start) that check a segment of ``length`` m: one per quarter cell. Round-off
    of a length (0.25 m + 1e-17) must not add a sample: the driver checks a forward step with the
    nominal length and the motion with the actual one, and both must test the same points."""
    return max(1, int(np.ceil(length / (0.25 * resolution) - 1e-9)))


def advance(navmap: NavigableMap, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The farthest free plane point on the segment ``p`` -> ``q`` reachable from ``p`` (``p`` itself
    when the first sample past it is blocked)."""
    n = segment_samples(float(np.linalg.norm(q - p)), navmap.frame.resolution)
    t = np.arange(1, n + 1) / n
    free = navmap.is_navigable_plane(p[None] + t[:, None] * (q - p)[None])
    if free.all():
        return q.copy()
    first_blocked = int(np.argmin(free))
    return p.copy() if first_blocked == 0 else p + t[first_blocked - 1] * (q - p)


def _boundary_normal(navmap: NavigableMap, point: np.ndarray) -> np.ndarray:
    """Unit plane vector pointing from the nearest obstacle into free space at ``point``."""
    grad = navmap._cache.get("sdf_gradient")
    if grad is None:
        import cv2

        nav = np.pad(navmap.grid, 1).astype(np.uint8)
        inside = cv2.distanceTransform(nav, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        outside = cv2.distanceTransform(1 - nav, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        sdf = cv2.GaussianBlur((inside - outside)[1:-1, 1:-1], (5, 5), 0)
        g_row, g_col = np.gradient(sdf)
        grad = np.stack([g_col, g_row], axis=-1)  # plane order (X2, Y2): columns grow along X2
        navmap._cache["sdf_gradient"] = grad
    r, c = navmap.clip_cells(navmap.frame.to_cell(point))
    g = grad[int(r), int(c)]
    norm = float(np.linalg.norm(g))
    return g / norm if norm > 0 else np.zeros(2)


def try_move(navmap: NavigableMap, p, q, sliding: bool) -> tuple[np.ndarray, bool]:
    """Move from plane point ``p`` toward ``q``: ``(end point, collided)``."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    end = advance(navmap, p, q)
    if np.linalg.norm(end - q) <= COLLISION_EPS:
        return end, False
    if not sliding:
        return p.copy(), True
    rest = q - end
    normal = _boundary_normal(navmap, end)
    into = float(rest @ normal)
    if into < 0:
        rest = rest - into * normal
    if np.linalg.norm(rest) > COLLISION_EPS:
        end = advance(navmap, end, end + rest)
    return end, True
