"""Depth back-projection, input checks, and the free-space polygon carved by the depth rays.

Pixel ``(u, v)`` has its centre at ``(u + 0.5, v + 0.5)`` in the intrinsics' coordinates, so with
``cx = W / 2`` the principal ray passes through the image centre (Habitat's pinhole model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError


@dataclass(frozen=True)
class DepthCounts:
    """What happened to the pixels of one depth frame (counts of pixels)."""

    total: int
    valid: int
    non_finite: int
    non_positive: int
    too_near: int
    no_return: int

    @property
    def ignored(self) -> int:
        return self.total - self.valid


def check_depth(depth, intrinsics: CameraIntrinsics) -> np.ndarray:
    """The depth image as float32 (H, W); a size that differs from the intrinsics is an error."""
    d = np.asarray(depth)
    if d.ndim == 3 and d.shape[2] == 1:
        d = d[..., 0]
    if d.ndim != 2:
        raise GeometryError(f"depth image: expected a 2-D (H, W) array, found shape {d.shape}")
    if d.shape != (intrinsics.height, intrinsics.width):
        raise GeometryError(
            f"depth image is {d.shape[1]}x{d.shape[0]} (WxH) but the intrinsics are "
            f"{intrinsics.width}x{intrinsics.height}"
        )
    if not np.issubdtype(d.dtype, np.number):
        raise GeometryError(f"depth image: expected numbers, found dtype {d.dtype}")
    return d.astype(np.float32, copy=False)


def check_pose(T, tolerance: float = 1e-3) -> np.ndarray:
    """A 4x4 rigid transform as float64; a non-rigid or non-finite matrix is an error."""
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4):
        raise GeometryError(f"camera pose: expected a 4x4 matrix, found shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise GeometryError("camera pose contains NaN or inf")
    # np.allclose(M[3], [0, 0, 0, 1], atol=1e-9) written out (np.allclose costs 20 us a call)
    last = M[3].tolist()
    if not all(abs(v - w) <= 1e-9 + 1e-5 * abs(w) for v, w in zip(last, (0.0, 0.0, 0.0, 1.0), strict=True)):
        raise GeometryError(f"camera pose: last row must be [0, 0, 0, 1], found {last}")
    # max |R^T R - I| and the determinant in Python floats (a 3x3 in numpy costs 40 us a call)
    (a, b, c), (d, e, f), (g, h, i) = M[:3, :3].tolist()
    cols = ((a, d, g), (b, e, h), (c, f, i))
    err = max(abs(sum(p * q for p, q in zip(cols[j], cols[k], strict=True)) - (1.0 if j == k else 0.0))
              for j in range(3) for k in range(j, 3))
    if err > tolerance or a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) <= 0:
        R = M[:3, :3]
        raise GeometryError(
            f"camera pose rotation is not a rotation (max |R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.3g}); "
            "a non-unit quaternion upstream?"
        )
    return M


def quaternion_to_matrix(q, tolerance: float = 1e-2) -> np.ndarray:
    """3x3 rotation of a quaternion ``(x, y, z, w)``.

    A norm within ``tolerance`` of 1 is renormalised (float round-off in logs); a farther norm, zero
    or non-finite components are an error rather than a silently skewed map.
    """
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=float).reshape(4))
    n = float(np.sqrt(x * x + y * y + z * z + w * w))
    if not np.isfinite(n) or abs(n - 1.0) > tolerance:
        raise GeometryError(f"quaternion (x, y, z, w) = {(x, y, z, w)} has norm {n:.6g}; expected 1 (+-{tolerance})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pose_matrix(position, quaternion, tolerance: float = 1e-2) -> np.ndarray:
    """4x4 transform from a position (3,) and a quaternion ``(x, y, z, w)`` (see ``quaternion_to_matrix``)."""
    T = np.eye(4)
    T[:3, :3] = quaternion_to_matrix(quaternion, tolerance)
    T[:3, 3] = np.asarray(position, dtype=float).reshape(3)
    return T


@lru_cache(maxsize=8)
def _rays(intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H*W, 3) camera-frame ray directions with z = 1 (cached per intrinsics)."""
    u = (np.arange(intrinsics.width) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) + 0.5 - intrinsics.cy) / intrinsics.fy
    uu, vv = np.meshgrid(u, v)
    rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)
    rays.setflags(write=False)
    return rays


def backproject(depth: np.ndarray, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray,
                min_depth: float, max_depth: float) -> tuple[np.ndarray, DepthCounts]:
    """World points (N, 3) of the valid pixels of a checked depth image, and the pixel counts.

    Invalid pixels (NaN, inf, <= 0, nearer than ``min_depth``, at or beyond ``max_depth``) are
    dropped and counted, never projected.
    """
    d = depth.ravel()
    finite = np.isfinite(d)
    dz = np.where(finite, d, 0.0)
    positive = finite & (dz > 0)
    near = positive & (dz < min_depth)
    far = positive & (dz >= max_depth)
    valid = positive & ~near & ~far
    counts = DepthCounts(
        total=int(d.size), valid=int(valid.sum()), non_finite=int((~finite).sum()),
        non_positive=int((finite & ~positive).sum()), too_near=int(near.sum()), no_return=int(far.sum()),
    )
    pts_cam = _rays(intrinsics)[valid] * dz[valid, None]
    return transform_points(T_world_camera, pts_cam), counts


@lru_cache(maxsize=8)
def _pixel_uv(intrinsics: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The x and y columns of :func:`_rays` as contiguous arrays, of every ``stride``-th pixel along
    both axes (row-major, as ``depth[::stride, ::stride].ravel()``; cached per intrinsics)."""
    rays = _rays(intrinsics)
    grid = rays.reshape(intrinsics.height, intrinsics.width, 3)[::stride, ::stride]
    u, v = np.ascontiguousarray(grid[..., 0]).ravel(), np.ascontiguousarray(grid[..., 1]).ravel()
    u.setflags(write=False)
    v.setflags(write=False)
    return u, v


@lru_cache(maxsize=8)
def _pixel_columns(intrinsics: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray, float]:
    """The column (of the strided image) of every ``stride``-th pixel, row-major as :func:`_pixel_uv`;
    each column's x at depth 1; and the largest ``|x| + |y|`` bound of the pixels (``max |x| + max |y|``)."""
    U, V = _pixel_uv(intrinsics, stride)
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
        return _column_directions(*self.key)


#: 2**-53: the unit roundoff of float64
_EPS = float(np.finfo(np.float64).eps) / 2


@lru_cache(maxsize=64)
def _column_directions(intrinsics: CameraIntrinsics, stride: int, r00: float, r02: float, r20: float,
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
    error = 16.0 * _EPS * scale + 32.0 * _EPS
    if not error < 1e-6:
        return None
    # Distances: a column's points lie at z n from the camera (n = |u c_x + c_z|, with c_x, c_z the
    # camera's x and z axes in the plane: n >= 1 up to the rotation tolerance), and each computed
    # distance is within 40 eps z scale of that (the coordinates' error above, the subtraction,
    # squares, sum and sqrt). Two float32 depths z1 < z2 differ by at least z1 2**-24, so their
    # points' computed distances keep their order when the bounds at z1 and at z2 (< 2 z1, else the
    # gap is larger still), 120 eps z1 scale, stay below z1 2**-24 n: 256 eps scale < 2**-24 holds
    # it for any n >= 1/2 (and z >= min_depth >= 2**-100 keeps the depths normal).
    monotone = 256.0 * _EPS * scale < 2.0**-24 and min_depth >= 2.0**-100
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
    finite = np.isfinite(d)
    dz = d if finite.all() else np.where(finite, d, np.float32(0.0))
    positive = finite & (dz > 0)
    near = positive & (dz < min_depth)
    far = positive & (dz >= max_depth)
    valid = positive & ~near & ~far
    n_valid = int(np.count_nonzero(valid))
    counts = DepthCounts(
        total=int(d.size), valid=n_valid, non_finite=int(d.size - np.count_nonzero(finite)),
        non_positive=int(np.count_nonzero(finite & ~positive)), too_near=int(np.count_nonzero(near)),
        no_return=int(np.count_nonzero(far)),
    )
    U, V = _pixel_uv(intrinsics, stride)
    # the first row holding a valid pixel: a sparse frame leaves the top rows out (0), and when every
    # pixel from there on is valid the points are that block's, in the same order, without gathers
    start = 0
    if 0 < n_valid < d.size:
        start = int(np.argmax(valid.reshape(sub.shape).any(axis=1))) * sub.shape[1]
    level = _level_columns(intrinsics, stride, T_world_camera, min_depth)
    cols = _pixel_columns(intrinsics, stride)[0] if level is not None else None
    gathered = None  # the valid points' pixels, when they are not every pixel from start on
    if n_valid == d.size - start:  # every pixel (from the first valid row) valid: no gathers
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
    overhead = h >= z_max
    below = h < -z_min

    def plane_of(xs: np.ndarray, zs: np.ndarray, ys) -> np.ndarray:
        # built as (2, N) and returned as its (N, 2) transpose, so each coordinate column is
        # contiguous for the per-column work downstream (bearings, cells); ys() gives the points' y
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

    is_obstacle = (h > z_min) & ~overhead
    obstacle_count = int(np.count_nonzero(is_obstacle))
    if level is None:
        sel = np.flatnonzero(is_obstacle)
        obstacles = plane_of(x[sel], z[sel], lambda: y[sel])
        obstacle_cols = None
    else:
        first = _first_of_runs(is_obstacle, None if gathered is None else gathered - start, d[start:], sub.shape[1])
        pix = first + start  # pixels of the strided image
        zs = d[pix].astype(np.float64)
        u_all, v_all = _pixel_uv(intrinsics, stride)
        obstacles = plane_of(u_all[pix] * zs, zs, lambda: v_all[pix] * zs)
        obstacle_cols = _pixel_columns(intrinsics, stride)[0][pix]
    np.abs(h, out=tmp)
    sel_floor = np.flatnonzero(tmp <= z_min)

    def floor_of() -> np.ndarray:
        return plane_of(x[sel_floor], z[sel_floor], lambda: y[sel_floor])

    columns = None
    if level is not None:
        nearest = farthest = None
        floor_cols = cols[sel_floor]
        if level[2] and d.dtype == np.float32:
            u_col = _pixel_columns(intrinsics, stride)[1]

            def extreme(c: np.ndarray, depths: np.ndarray, reduce, none: float):
                # each column's extreme depth, and its point (a zero y term: see classify_depth)
                best = np.full(u_col.size, none)
                reduce.at(best, c, depths)
                has = np.flatnonzero(best != none)
                zc = best[has]
                return has, plane_of(u_col[has] * zc, zc, lambda: np.zeros_like(zc))

            nearest = extreme(obstacle_cols, zs, np.minimum, np.inf)
            farthest = extreme(floor_cols, z[sel_floor], np.maximum, 0.0)
        columns = ColumnBearings(level[0], obstacle_cols, floor_cols, level[1], nearest, farthest)
    return FramePoints(counts, obstacles, obstacle_count, int(sel_floor.size), int(np.count_nonzero(overhead)),
                       int(np.count_nonzero(below)), floor_of, columns)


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


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) points mapped by a 4x4 transform.

    Written as three broadcast products: ``points @ R.T`` with an inner dimension of 3 ran 10x
    slower here (a BLAS call per small row block, worse under CPU contention).
    """
    R, t = T[:3, :3], T[:3, 3]
    return points[:, 0:1] * R[:, 0] + points[:, 1:2] * R[:, 1] + points[:, 2:3] * R[:, 2] + t


def camera_plane_forward(T_world_camera: np.ndarray) -> np.ndarray:
    """Unit plane direction the camera looks along (its optical axis, or image-up when looking straight down)."""
    for axis, sign in ((2, 1.0), (1, -1.0)):
        f = habitat_to_plane(sign * T_world_camera[:3, axis])
        n = float(np.hypot(f[0], f[1]))
        if n > 1e-6:
            return f / n
    raise GeometryError("camera pose has no horizontal direction")  # unreachable for a rotation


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
    d = _column_directions(*key)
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
    margin = 4.0 * (columns.error / angle_step + 4.0 * _EPS * (np.pi / angle_step + n_bins))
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


def backproject_mask(depth: np.ndarray, mask: np.ndarray, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray,
                     min_depth: float, max_depth: float) -> tuple[np.ndarray, int]:
    """World points (N, 3) of the mask's pixels with valid depth (as :func:`backproject`), and N.

    Only the mask's pixels are touched, so a small mask in a large frame costs little.
    """
    idx = np.flatnonzero(np.asarray(mask, dtype=bool).ravel())
    d = np.asarray(depth, dtype=np.float32).ravel()[idx]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(d) & (d >= min_depth) & (d < max_depth) & (d > 0)
    pts_cam = _rays(intrinsics)[idx[valid]] * d[valid, None]
    return transform_points(T_world_camera, pts_cam), int(valid.sum())
