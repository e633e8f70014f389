"""A depth frame's obstacle and floor points for the obstacle map: :func:`classify_depth`, the lean
form of :func:`~evaltool.geometry.projection.backproject` followed by the map's height test (the same
values, bit for bit), and a level camera's pixel columns (:class:`ColumnBearings`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.geometry.projection import DepthCounts, pixel_uv


@lru_cache(maxsize=8)
def _pixel_columns(intrinsics: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray, float]:
    """The column (of the strided image) of every ``stride``-th pixel, row-major as :func:`pixel_uv`;
    each column's x at depth 1; and the largest ``|x| + |y|`` bound of the pixels (``max |x| + max |y|``)."""
    U, V = pixel_uv(intrinsics, stride)
    width = len(range(0, intrinsics.width, stride))
    cols = np.tile(np.arange(width, dtype=np.int32), len(range(0, intrinsics.height, stride)))
    cols.setflags(write=False)
    return cols, U[:width], float(np.abs(U).max() + np.abs(V).max())


@dataclass(frozen=True)
class ColumnBearings:
    """The pixel columns of a level camera's points, which share a bearing per column.

    When the camera's image-down axis is exactly vertical (no roll or pitch: ``R[0, 1] == R[2, 1]
    == 0``), the rays of one pixel column span a vertical plane through the camera centre, so every
    point of the column lies on one plane ray from the camera: the column's bearing is each point's,
    up to the rounding of the point's coordinates. :func:`free_space_polygon_split` then bins the
    columns instead of every point (one ``arctan2`` per column, not per point: ``arctan2`` is a
    scalar libm call per point on CPUs without AVX-512), and bins per point only the points of a
    column whose bearing lies within ``error`` of a bin border, so the bins are those of the per-point
    computation.

    The points of one column also lie on one plane ray in depth order: the nearer a point's depth,
    the nearer the camera. So where the rounding of a distance is far below the spacing of float32
    depths (:func:`_level_columns`), the column's nearest obstacle point and farthest floor point
    (:attr:`nearest_obstacle`, :attr:`farthest_floor`) have the column's extreme distances as
    :func:`_bearing_bins` computes them from every point, and :func:`frame_free_space` bins those
    two points per column instead of every point.

    Attributes:
        key: (intrinsics, stride, R[0, 0], R[0, 2], R[2, 0], R[2, 2]): what the columns' directions
            depend on (they are cached per key: a step forward keeps the rotation).
        obstacle, floor: (M_o,), (N_f,) column of each obstacle / floor point.
        error: bound (rad) on how far a point's bearing, as :func:`_bearing_bins` computes it, lies
            from its column's, as computed from :attr:`directions`.
        nearest_obstacle, farthest_floor: (columns (K,), plane positions (K, 2)) of each column's
            obstacle point of least depth and floor point of greatest depth, over the columns that
            have one; ``None`` where depths are not float32 or the bound does not hold.
    """

    key: tuple
    obstacle: np.ndarray
    floor: np.ndarray
    error: float
    nearest_obstacle: tuple[np.ndarray, np.ndarray] | None = None
    farthest_floor: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def directions(self) -> np.ndarray:
        """(W, 2) plane direction of each column's rays (at depth 1; read-only)."""
        return column_directions(*self.key)


#: 2**-53: the unit roundoff of float64
UNIT_ROUNDOFF = float(np.finfo(np.float64).eps) / 2


@lru_cache(maxsize=64)
def column_directions(intrinsics: CameraIntrinsics, stride: int, r00: float, r02: float, r20: float,
                       r22: float) -> np.ndarray:
    """(W, 2) plane directions of a level camera's pixel columns (:attr:`ColumnBearings.key`)."""
    _, u, _ = _pixel_columns(intrinsics, stride)
    directions = np.empty((u.size, 2))
    directions[:, 0] = -(u * r20 + r22)
    directions[:, 1] = -(u * r00 + r02)
    directions.setflags(write=False)
    return directions


def _level_columns(intrinsics: CameraIntrinsics, stride: int, T: np.ndarray,
                   min_depth: float) -> tuple[tuple, float, bool] | None:
    """The :attr:`ColumnBearings.key` of a level camera, the error bound of :class:`ColumnBearings`
    and whether a column's extreme depths give its extreme distances (of float32 depths); ``None``
    when the camera is not level or the bound is not small."""
    R, t = T[:3, :3], T[:3, 3]
    if R[0, 1] != 0.0 or R[2, 1] != 0.0 or not min_depth > 0.0:
        return None
    uv_extent = _pixel_columns(intrinsics, stride)[2]
    # A point at depth z in [min_depth, max_depth] has plane coordinates -(x R[r, 0] + y R[r, 1] +
    # z R[r, 2] + t[r]) (r = 2, 0), each within 8 eps of the sum of its terms' magnitudes, and lies
    # at least z from the camera in the plane (the camera's x and z axes are horizontal and unit):
    # its bearing, after the subtraction of the camera's position, the cross and dot products and
    # arctan2, is within 16 eps (|u| + |v| + 2 + |t| / min_depth) + 32 eps of the column's (the
    # products' and arctan2's own rounding, the point's and the column's).
    scale = uv_extent + 2.0 + max(abs(float(t[0])), abs(float(t[2]))) / min_depth
    error = 16.0 * UNIT_ROUNDOFF * scale + 32.0 * UNIT_ROUNDOFF
    if not error < 1e-6:
        return None
    # Distances: a column's points lie at z n from the camera (n = |u c_x + c_z|, with c_x, c_z the
    # camera's x and z axes in the plane: n >= 1 up to the rotation tolerance), and each computed
    # distance is within 40 eps z scale of that (the coordinates' error above, the subtraction,
    # squares, sum and sqrt). Two float32 depths z1 < z2 differ by at least z1 2**-24, so their
    # points' computed distances keep their order when the bounds at z1 and at z2 (< 2 z1, else the
    # gap is larger still), 120 eps z1 scale, stay below z1 2**-24 n: 256 eps scale < 2**-24 holds
    # it for any n >= 1/2 (and z >= min_depth >= 2**-100 keeps the depths normal).
    monotone = 256.0 * UNIT_ROUNDOFF * scale < 2.0**-24 and min_depth >= 2.0**-100
    key = (intrinsics, int(stride), float(R[0, 0]), float(R[0, 2]), float(R[2, 0]), float(R[2, 2]))
    return key, error, monotone


@dataclass(frozen=True)
class FramePoints:
    """The valid depth pixels of one frame split by height above the floor (see :func:`classify_depth`).

    Attributes:
        counts: the depth pixel counts.
        obstacles: (M_o, 2) plane positions of the obstacle points (``z_min < h < z_max``), in pixel
            order. When the camera is level, a point whose pixel has the same depth as the obstacle
            pixel just above it is left out: a level camera's point lies where its column and depth
            put it, whatever its row, so the two positions are the same (see :func:`classify_depth`).
            Without a level camera every obstacle point is here (``M_o == obstacle_count``).
        obstacle_count: N_o, how many obstacle points there are (left-out repeats included).
        floor_count: N_f, how many floor points (``|h| <= z_min``) there are.
        overhead / below_floor: how many valid points lie at or above ``z_max`` / below ``-z_min``.
        columns: the points' pixel columns when the camera is level (:class:`ColumnBearings`), else ``None``.
    """

    counts: DepthCounts
    obstacles: np.ndarray
    obstacle_count: int
    floor_count: int
    overhead: int
    below_floor: int
    #: computes :attr:`floor` (on first use: the map's free space needs only each column's farthest)
    floor_of: Callable[[], np.ndarray] = field(repr=False, compare=False)
    columns: ColumnBearings | None = None

    @cached_property
    def floor(self) -> np.ndarray:
        """(N_f, 2) plane positions of the floor points, in pixel order."""
        return self.floor_of()


def classify_depth(depth: np.ndarray, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray,
                   min_depth: float, max_depth: float, floor_height: float, z_min: float,
                   z_max: float, stride: int = 1) -> FramePoints:
    """What :func:`backproject` followed by the obstacle map's height test gives, computed lean.

    The height of every valid point is computed first (one row of the transform), and the plane
    coordinates only for the obstacle and floor points the map uses (overhead and below-floor points
    are only counted). Each coordinate is the same floating-point expression, in the same order, as
    :func:`backproject` and :func:`transform_points`, so the values are bit-identical to theirs.
    ``stride`` > 1 uses every ``stride``-th pixel along both axes only (the counts are of those).

    A level camera (:class:`ColumnBearings`) puts a point where its column's ``x`` at depth 1 and its
    depth put it: the row only enters the height, and the position through a term that is a signed
    zero (``y R[r, 1]`` with ``R[r, 1] == 0``), which can at most flip the sign of a zero coordinate
    (no cell, distance or bearing downstream tells the two apart). So an obstacle pixel whose depth
    equals that of the obstacle pixel just above it (the rows of a vertical surface, as a renderer
    gives them) has that pixel's position, and only the first of each such run is projected:
    :attr:`FramePoints.obstacles` holds every distinct position of the frame's obstacle points, fewer
    times (a tenth of them on gen-r2r frames).
    """
    sub = depth[::stride, ::stride] if stride > 1 else depth
    d = sub.ravel()
    dz, valid, counts = _valid_pixels(d, min_depth, max_depth)
    U, V = pixel_uv(intrinsics, stride)
    # the first row holding a valid pixel: a sparse frame leaves the top rows out (0), and when every
    # pixel from there on is valid the points are that block's, in the same order, without gathers
    start = 0
    if 0 < counts.valid < d.size:
        start = int(np.argmax(valid.reshape(sub.shape).any(axis=1))) * sub.shape[1]
    level = _level_columns(intrinsics, stride, T_world_camera, min_depth)
    cols = _pixel_columns(intrinsics, stride)[0] if level is not None else None
    gathered = None  # the valid points' pixels, when they are not every pixel from start on
    if counts.valid == d.size - start:  # every pixel (from the first valid row) valid: no gathers
        z = dz[start:].astype(np.float64)
        U, V = U[start:], V[start:]
        cols = None if cols is None else cols[start:]
    else:
        idx = gathered = np.flatnonzero(valid)
        z, U, V = dz[idx].astype(np.float64), U[idx], V[idx]
        cols = None if cols is None else cols[idx]
    # in place where possible (each temporary of a 256x256 frame is half a megabyte); the order of
    # the operations is that of transform_points, so every value is the same
    x = U * z
    y = V * z
    R, t = T_world_camera[:3, :3].tolist(), T_world_camera[:3, 3].tolist()
    h, tmp = _heights(x, y, z, R, t, floor_height)
    overhead = h >= z_max
    below = h < -z_min
    is_obstacle = (h > z_min) & ~overhead
    obstacle_count = int(np.count_nonzero(is_obstacle))
    if level is None:
        sel = np.flatnonzero(is_obstacle)
        obstacles = _plane_of(R, t, x[sel], z[sel], lambda: y[sel])
    else:
        first = _first_of_runs(is_obstacle, None if gathered is None else gathered - start, d[start:], sub.shape[1])
        pix = first + start  # pixels of the strided image
        zs = d[pix].astype(np.float64)
        u_all, v_all = pixel_uv(intrinsics, stride)
        obstacles = _plane_of(R, t, u_all[pix] * zs, zs, lambda: v_all[pix] * zs)
        obstacle_cols = _pixel_columns(intrinsics, stride)[0][pix]
    np.abs(h, out=tmp)
    sel_floor = np.flatnonzero(tmp <= z_min)

    def floor_of() -> np.ndarray:
        return _plane_of(R, t, x[sel_floor], z[sel_floor], lambda: y[sel_floor])

    columns = None
    if level is not None:
        floor_cols = cols[sel_floor]
        extremes = level[2] and d.dtype == np.float32
        nearest = _column_extremes(intrinsics, stride, R, t, obstacle_cols, zs, np.minimum, np.inf) if extremes else None
        farthest = (_column_extremes(intrinsics, stride, R, t, floor_cols, z[sel_floor], np.maximum, 0.0)
                    if extremes else None)
        columns = ColumnBearings(level[0], obstacle_cols, floor_cols, level[1], nearest, farthest)
    return FramePoints(counts, obstacles, obstacle_count, int(sel_floor.size), int(np.count_nonzero(overhead)),
                       int(np.count_nonzero(below)), floor_of, columns)


def _valid_pixels(d: np.ndarray, min_depth: float, max_depth: float) -> tuple[np.ndarray, np.ndarray, DepthCounts]:
    """The depths with non-finite ones as 0, which pixels are valid (``min_depth <= d < max_depth``), and the counts."""
    finite = np.isfinite(d)
    dz = d if finite.all() else np.where(finite, d, np.float32(0.0))
    positive = finite & (dz > 0)
    near = positive & (dz < min_depth)
    far = positive & (dz >= max_depth)
    valid = positive & ~near & ~far
    counts = DepthCounts(
        total=int(d.size), valid=int(np.count_nonzero(valid)), non_finite=int(d.size - np.count_nonzero(finite)),
        non_positive=int(np.count_nonzero(finite & ~positive)), too_near=int(np.count_nonzero(near)),
        no_return=int(np.count_nonzero(far)),
    )
    return dz, valid, counts


def _heights(x: np.ndarray, y: np.ndarray, z: np.ndarray, R: list, t: list, floor_height: float):
    """Each point's height above the floor (the transform's row 1, as :func:`transform_points` computes
    it), and a scratch array of its size."""
    # A term whose rotation entry is 0 (a level camera: no roll or pitch) is a signed zero. Adding
    # one leaves a nonzero sum as it is, and turns a zero sum into a zero of either sign, which the
    # translation (when nonzero) then replaces by itself: so such terms are left out only where the
    # translation is nonzero, and every value stays the same.
    if R[1][0] == 0.0 and R[1][2] == 0.0 and t[1] != 0.0:
        h = y * R[1][1]
        tmp = np.empty_like(h)
    else:
        h = x * R[1][0]
        tmp = y * R[1][1]
        h += tmp
        np.multiply(z, R[1][2], out=tmp)
        h += tmp
    h += t[1]
    h -= floor_height
    return h, tmp


def _plane_of(R: list, t: list, xs: np.ndarray, zs: np.ndarray, ys: Callable[[], np.ndarray]) -> np.ndarray:
    """(N, 2) plane positions of camera points (x, y, z) under the transform (R, t); ``ys()`` gives the
    points' y, computed only where its term is not a signed zero (see :func:`_heights`)."""
    # built as (2, N) and returned as its (N, 2) transpose, so each coordinate column is
    # contiguous for the per-column work downstream (bearings, cells)
    out = np.empty((2, xs.size))
    part = np.empty_like(xs)
    for col, row in ((0, 2), (1, 0)):
        acc = xs * R[row][0]
        if R[row][1] != 0.0 or t[row] == 0.0:  # else a signed zero (see above)
            np.multiply(ys(), R[row][1], out=part)
            acc += part
        np.multiply(zs, R[row][2], out=part)
        acc += part
        acc += t[row]
        np.negative(acc, out=out[col])
    return out.T


def _column_extremes(intrinsics: CameraIntrinsics, stride: int, R: list, t: list, c: np.ndarray, depths: np.ndarray,
                     reduce, none: float) -> tuple[np.ndarray, np.ndarray]:
    """(columns, plane positions) of each column's extreme depth (``reduce``: least or greatest; ``none``:
    the value of a column without points) and its point (a zero y term: see :func:`classify_depth`)."""
    u_col = _pixel_columns(intrinsics, stride)[1]
    best = np.full(u_col.size, none)
    reduce.at(best, c, depths)
    has = np.flatnonzero(best != none)
    zc = best[has]
    return has, _plane_of(R, t, u_col[has] * zc, zc, lambda: np.zeros_like(zc))


def _first_of_runs(is_obstacle: np.ndarray, block_index: np.ndarray | None, d: np.ndarray, width: int) -> np.ndarray:
    """Positions in ``d`` (a block of whole rows of the strided image, row-major) of the obstacle
    points that begin a run: the pixel just above is not an obstacle point or has another depth
    (see :func:`classify_depth`).

    ``is_obstacle`` is over the valid points, which are every pixel of the block (``block_index``
    None) or those at ``block_index``.
    """
    if block_index is None:
        obstacle = is_obstacle
    else:
        obstacle = np.zeros(d.size, dtype=bool)
        obstacle[block_index] = is_obstacle
    repeat = d[width:] == d[:-width]  # the pixel above has the same depth
    repeat &= obstacle[width:]
    repeat &= obstacle[:-width]
    first = obstacle.copy()
    first[width:] &= ~repeat
    return np.flatnonzero(first)
