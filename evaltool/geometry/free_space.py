"""The free-space polygon one frame's depth rays carve (star-shaped around the camera), from its
points binned by bearing; a level camera's points are binned by their pixel columns
(:class:`~evaltool.geometry.depth_points.ColumnBearings`), giving the same bins."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from evaltool.geometry.depth_points import UNIT_ROUNDOFF, ColumnBearings, FramePoints, column_directions


def free_space_polygon(origin, forward, points_2d: np.ndarray, is_obstacle: np.ndarray,
                       is_floor: np.ndarray, angle_step: float) -> np.ndarray | None:
    """The plane polygon (M, 2) swept by the depth rays: free space seen by one frame.

    Points are binned by bearing around ``origin`` (relative to ``forward``, bins ``angle_step``
    radians wide). A bin's free range is its nearest obstacle point's distance, or, with no obstacle,
    its farthest floor point's distance; bins with neither carve nothing. The polygon is star-shaped
    around ``origin``, so ``cv2.fillPoly`` fills it exactly. ``None`` when nothing is carved.
    """
    pts = np.asarray(points_2d, dtype=float).reshape(-1, 2)
    return free_space_polygon_split(origin, forward, pts[is_obstacle], pts[is_floor], angle_step)


def _bins_of(fwd: np.ndarray, rx: np.ndarray, ry: np.ndarray, angle_step: float, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """(bin index, bin coordinate ``(bearing + pi) / angle_step``) of plane offsets ``(rx, ry)``."""
    cross = fwd[0] * ry
    cross -= fwd[1] * rx
    dot = rx * fwd[0]
    dot += ry * fwd[1]
    bearing = np.arctan2(cross, dot)
    bearing += np.pi
    bearing /= angle_step
    return np.clip(bearing.astype(np.int64), 0, n_bins - 1), bearing


@lru_cache(maxsize=64)
def _column_coords(key: tuple, fwd0: float, fwd1: float, angle_step: float, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Each column's bin and the fractional part of its bin coordinate (read-only; cached per
    rotation and forward direction)."""
    d = column_directions(*key)
    b, coord = _bins_of(np.array([fwd0, fwd1]), d[:, 0], d[:, 1], angle_step, n_bins)  # reads them only
    frac = coord - np.floor(coord)
    b.setflags(write=False)
    frac.setflags(write=False)
    return b, frac


def _column_bins(fwd: np.ndarray, columns: ColumnBearings, angle_step: float, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Each column's bin and whether every point of the column is sure to share it: its bin
    coordinate lies farther than the points' error (:class:`ColumnBearings`) from a bin border."""
    b, frac = _column_coords(columns.key, float(fwd[0]), float(fwd[1]), float(angle_step), int(n_bins))
    # the points' coordinates differ from the column's by at most error / angle_step, plus the
    # rounding of adding pi and dividing (an ulp of each result), with a factor 4 to spare
    margin = 4.0 * (columns.error / angle_step + 4.0 * UNIT_ROUNDOFF * (np.pi / angle_step + n_bins))
    return b, (frac > margin) & (frac < 1.0 - margin)


def _bearing_bins(o: np.ndarray, fwd: np.ndarray, points: np.ndarray, angle_step: float, n_bins: int,
                  columns: np.ndarray | None = None, column_bins=None):
    """(bin index, distance) of each plane point around ``o`` (bearing relative to ``fwd``).

    With ``columns`` (each point's pixel column) and ``column_bins`` (:func:`_column_bins`), a
    point takes its column's bin unless the column is near a border, where it is binned itself.
    """
    # per coordinate column (contiguous in classify_depth's points); sqrt(dx^2 + dy^2), not
    # np.hypot, which is a scalar libm call per point here (8x slower) and can differ in the last bit
    rx = points[:, 0] - o[0]
    ry = points[:, 1] - o[1]
    if columns is None:
        b, _ = _bins_of(fwd, rx, ry, angle_step, n_bins)
    else:
        col_bin, col_safe = column_bins
        b = col_bin[columns]
        if not col_safe.all():
            near = np.flatnonzero(~col_safe[columns])
            if near.size:
                b[near], _ = _bins_of(fwd, rx[near], ry[near], angle_step, n_bins)
    rx *= rx
    ry *= ry
    rx += ry
    return b, np.sqrt(rx, out=rx)


def free_space_polygon_split(origin, forward, obstacles: np.ndarray, floor: np.ndarray,
                             angle_step: float, columns: ColumnBearings | None = None) -> np.ndarray | None:
    """:func:`free_space_polygon` of obstacle points (N_o, 2) and floor points (N_f, 2) given apart
    (each point's bearing and distance are computed exactly as there, so the polygon is the same).

    ``columns`` (:attr:`FramePoints.columns`, with ``origin`` the camera's plane position): the
    points are binned by their pixel columns' bearings, giving the same bins.
    """
    o = np.asarray(origin, dtype=float)
    fwd = np.asarray(forward, dtype=float)
    n_bins = int(np.ceil(2 * np.pi / angle_step))
    col_bins = None if columns is None else _column_bins(fwd, columns, angle_step, n_bins)
    obst = np.full(n_bins, np.inf)
    if len(obstacles):
        b, dist = _bearing_bins(o, fwd, obstacles, angle_step, n_bins, None if columns is None else columns.obstacle,
                                col_bins)
        np.minimum.at(obst, b, dist)
    floor_rng = np.zeros(n_bins)
    if len(floor):
        b, dist = _bearing_bins(o, fwd, floor, angle_step, n_bins, None if columns is None else columns.floor, col_bins)
        np.maximum.at(floor_rng, b, dist)
    return _polygon_of_ranges(o, fwd, obst, floor_rng, angle_step, n_bins)


def frame_free_space(origin, forward, points: FramePoints, angle_step: float) -> np.ndarray | None:
    """:func:`free_space_polygon_split` of a classified frame's points (``origin`` the camera's plane
    position): the same polygon, bit for bit.

    With a level camera's column extremes (:class:`ColumnBearings`), a column whose points all share
    its bin adds only its nearest obstacle point and its farthest floor point; the points of the
    columns near a bin border are binned one by one (the floor points are computed only then).
    """
    cols = points.columns
    if cols is None or cols.nearest_obstacle is None or cols.farthest_floor is None:
        return free_space_polygon_split(origin, forward, points.obstacles, points.floor, angle_step, cols)
    o = np.asarray(origin, dtype=float)
    fwd = np.asarray(forward, dtype=float)
    n_bins = int(np.ceil(2 * np.pi / angle_step))
    col_bin, col_safe = _column_bins(fwd, cols, angle_step, n_bins)
    obst = np.full(n_bins, np.inf)
    floor_rng = np.zeros(n_bins)
    for (c, pts), rng, reduce in ((cols.nearest_obstacle, obst, np.minimum), (cols.farthest_floor, floor_rng, np.maximum)):
        sure = np.flatnonzero(col_safe[c])
        if sure.size:
            b, dist = _bearing_bins(o, fwd, pts[sure], angle_step, n_bins, c[sure], (col_bin, col_safe))
            reduce.at(rng, b, dist)
    if not col_safe.all():  # the columns near a border: every point
        for of, c, rng, reduce in ((lambda: points.obstacles, cols.obstacle, obst, np.minimum),
                                   (lambda: points.floor, cols.floor, floor_rng, np.maximum)):
            near = np.flatnonzero(~col_safe[c])
            if near.size:
                b, dist = _bearing_bins(o, fwd, of()[near], angle_step, n_bins)
                reduce.at(rng, b, dist)
    return _polygon_of_ranges(o, fwd, obst, floor_rng, angle_step, n_bins)


def _polygon_of_ranges(o: np.ndarray, fwd: np.ndarray, obst: np.ndarray, floor_rng: np.ndarray, angle_step: float,
                       n_bins: int) -> np.ndarray | None:
    """The polygon of :func:`free_space_polygon` from each bin's nearest obstacle distance (inf: none)
    and farthest floor distance (0: none)."""
    rng = np.where(np.isfinite(obst), obst, floor_rng)
    used = np.nonzero(rng > 0)[0]
    if used.size == 0:
        return None
    # a frame spans < 360 degrees: start the sweep after the largest empty gap so it never wraps
    gaps = np.diff(np.concatenate([used, [used[0] + n_bins]]))
    start = (int(np.argmax(gaps)) + 1) % used.size
    lo = used[start]
    order = (np.arange(n_bins) + lo) % n_bins
    hi_count = int(((used[start - 1] - lo) % n_bins) + 1)
    bins = order[:hi_count]
    r = rng[bins]
    a0 = bins * angle_step - np.pi
    angles = np.stack([a0, a0 + angle_step], axis=1).ravel()
    radii = np.repeat(r, 2)
    ang = np.arctan2(fwd[1], fwd[0]) + angles
    verts = o + radii[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.vstack([o[None], verts])
