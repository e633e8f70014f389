"""The growable geometric memory M_G: obstacles, free / unknown / explored cells, trajectory, visited candidates.

Two layers are accumulated: ``hits`` (B_t, every cell that ever held an obstacle point) and
``explored`` (cells swept by depth rays, or holding a point). The derived layers follow the paper:
B'_t = B_t dilated by an ellipse, B''_t = closing of B'_t (``obstacles``), then inflation by
ceil(r_a / rho) cells (``inflated``); ``free`` = explored and not an obstacle; ``navigable`` =
free and not inflated. They are recomputed on demand once per map version.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError
from evaltool.geometry.config import MapConfig
from evaltool.geometry.grid import GridFrame
from evaltool.geometry.projection import (
    DepthCounts,
    camera_plane_forward,
    check_depth,
    check_pose,
    classify_depth,
    frame_free_space,
)


@dataclass(frozen=True)
class FrameProduct:
    """What a frame gives the map before the map's own state enters: its obstacle points, the
    free-space polygon of its rays (``None``: none) and the counts of :class:`UpdateStats` (read-only
    arrays; ``nbytes`` for :mod:`evaltool.frame_cache`)."""

    obstacles: np.ndarray
    polygon: np.ndarray | None
    pixels: DepthCounts
    obstacle_points: int
    floor_points: int
    overhead_points: int
    below_floor_points: int

    def __post_init__(self):
        for a in (self.obstacles, self.polygon):
            if a is not None:
                a.setflags(write=False)

    @property
    def nbytes(self) -> int:
        """The memory the product keeps: its arrays' (the whole array a view is of) and a little more."""
        return _held_bytes(self.obstacles) + (0 if self.polygon is None else _held_bytes(self.polygon)) + 256


def _held_bytes(a: np.ndarray) -> int:
    """The bytes an array keeps alive: its own, or those of the array it is a view of."""
    while isinstance(a.base, np.ndarray):
        a = a.base
    return int(a.nbytes)


def ellipse(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def disk(radius_cells: int) -> np.ndarray:
    """A filled disk of the given radius (cells): offsets with r^2 + c^2 <= radius^2."""
    r = np.arange(-radius_cells, radius_cells + 1)
    return ((r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells**2).astype(np.uint8)


@dataclass(frozen=True)
class UpdateStats:
    """What one update did.

    Attributes:
        pixels: the depth pixel counts (valid and each reason for ignoring a pixel), of the pixels the
            map used (every ``depth_stride``-th along both axes).
        obstacle_points / floor_points / overhead_points / below_floor_points: valid points by
            height above the floor (z_min < h < z_max, |h| <= z_min, h >= z_max, h < -z_min).
        free_carved: whether the rays carved any free space.
        grew: whether the map grew to hold this frame.
    """

    pixels: DepthCounts
    obstacle_points: int
    floor_points: int
    overhead_points: int
    below_floor_points: int
    free_carved: bool
    grew: bool


class _Box(NamedTuple):
    """A half-open cell window ``[r0, r1) x [c0, c1)``; empty when ``r0 >= r1`` or ``c0 >= c1``."""

    r0: int
    r1: int
    c0: int
    c1: int

    @classmethod
    def empty(cls) -> _Box:
        return cls(0, 0, 0, 0)

    @classmethod
    def around_pixels(cls, pts: np.ndarray, scale: int, shape) -> _Box:
        """The window (clipped to ``shape``) holding (N, 2) fixed-point ``(x, y)`` pixel coordinates
        (``scale`` units per pixel), with a margin of two cells."""
        lo = np.floor_divide(pts.min(axis=0), scale)
        hi = np.floor_divide(pts.max(axis=0), scale)
        return cls(int(lo[1]) - 2, int(hi[1]) + 3, int(lo[0]) - 2, int(hi[0]) + 3).clip(shape)

    @property
    def is_empty(self) -> bool:
        return self.r0 >= self.r1 or self.c0 >= self.c1

    @property
    def shape(self) -> tuple[int, int]:
        return self.r1 - self.r0, self.c1 - self.c0

    @property
    def slices(self) -> tuple[slice, slice]:
        return slice(self.r0, self.r1), slice(self.c0, self.c1)

    def union(self, other: _Box | None) -> _Box:
        if other is None or other.is_empty:
            return self
        if self.is_empty:
            return other
        return _Box(min(self.r0, other.r0), max(self.r1, other.r1), min(self.c0, other.c0), max(self.c1, other.c1))

    def grow(self, k: int, shape) -> _Box:
        """This window widened by ``k`` cells on every side, clipped to ``shape``."""
        if self.is_empty:
            return self
        return _Box(self.r0 - k, self.r1 + k, self.c0 - k, self.c1 + k).clip(shape)

    def clip(self, shape) -> _Box:
        return _Box(max(self.r0, 0), min(self.r1, shape[0]), max(self.c0, 0), min(self.c1, shape[1]))


LAYERS = ("obstacles", "inflated", "explored", "free", "navigable", "unknown")


def _inner(win: _Box, src: _Box) -> tuple[slice, slice]:
    """The slices of ``win`` inside an array covering ``src`` (``win`` lies inside ``src``)."""
    return slice(win.r0 - src.r0, win.r1 - src.r0), slice(win.c0 - src.c0, win.c1 - src.c0)


@dataclass(frozen=True)
class NavComponents:
    """The 8-connected components of a map version's navigable cells, labelled inside ``box``.

    Attributes:
        version: the map version they belong to.
        box: the window labelled (``labels`` covers it; every cell outside is impassable).
        labels: (box rows, box cols) int32 labels, 0 = impassable.
        shape: the map's shape.
    """

    version: int
    box: _Box
    labels: np.ndarray
    shape: tuple[int, int]

    def label(self, cell) -> int:
        """The component of ``(row, col)``; 0 for an impassable cell or one off the grid."""
        r, c = int(cell[0]) - self.box.r0, int(cell[1]) - self.box.c0
        if 0 <= r < self.labels.shape[0] and 0 <= c < self.labels.shape[1]:
            return int(self.labels[r, c])
        return 0

    def reachable_from(self, cell) -> np.ndarray:
        """(H, W) bool mask of the component of ``cell`` (all False when it is impassable)."""
        out = np.zeros(self.shape, dtype=bool)
        lab = self.label(cell)
        if lab:
            out[self.box.slices] = self.labels == lab
        return out


def _layer(name: str, doc: str) -> property:
    """A read-only derived layer of :class:`ObstacleMap` (recomputed once per map version)."""
    return property(lambda self: self._derived(name), doc=doc)


def _mark_flat(grid: np.ndarray, flat: np.ndarray) -> None:
    """Set the cells at C-order flat indices ``flat`` to 1: through a 1-D view of a C-contiguous grid
    (a third of ``np.put``'s time here, the same cells), else with ``np.put``."""
    if grid.flags.c_contiguous:
        grid.reshape(-1)[flat] = 1
    else:
        np.put(grid, flat, 1)


class ObstacleMap:
    """M_G over the BEV plane (see :mod:`evaltool.geometry.grid` for the cell convention)."""

    def __init__(self, config: MapConfig | None = None):
        self.config = config or MapConfig()
        self.frame: GridFrame | None = None
        self.hits = np.zeros((0, 0), dtype=np.uint8)
        self.explored_raw = np.zeros((0, 0), dtype=np.uint8)
        self.floor_height: float | None = None
        self.version = 0
        self._trajectory: list[tuple[float, float]] = []
        self._visited: list[tuple[float, float]] = []
        self._cache: dict[str, np.ndarray] = {}
        self._cache_version = -1
        self._work: dict[str, np.ndarray] = {}
        self._layers: dict[str, np.ndarray] = {}
        # incremental upkeep: the map version the dirty windows lead to (-1: recompute everything)
        self._pending_version = -1
        self._dirty_hits = _Box.empty()
        self._dirty_explored = _Box.empty()
        self._explored_box: _Box | None = None
        self._box_version = -1
        self._components: NavComponents | None = None

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_grids(cls, obstacles, explored, frame: GridFrame, floor_height: float = 0.0,
                   config: MapConfig | None = None) -> ObstacleMap:
        """A map from given B_t and explored grids (bool, ``frame.shape``), e.g. a rasterised plan."""
        m = cls(config)
        obstacles = np.asarray(obstacles, dtype=bool)
        explored = np.asarray(explored, dtype=bool)
        if obstacles.shape != tuple(frame.shape) or explored.shape != tuple(frame.shape):
            raise GeometryError(f"grids {obstacles.shape} / {explored.shape} do not match the frame {frame.shape}")
        if abs(frame.resolution - m.config.resolution) > 1e-12:
            raise GeometryError(f"frame resolution {frame.resolution} != config resolution {m.config.resolution}")
        m.frame = frame
        m.hits = obstacles.astype(np.uint8)
        m.explored_raw = (explored | obstacles).astype(np.uint8)
        m.floor_height = float(floor_height)
        m.version = 1
        return m

    # --- updates -----------------------------------------------------------------------------
    def update(self, obs: Observation, floor_height: float | None = None) -> UpdateStats:
        """Integrate an observation; the floor is ``floor_height`` or the agent position's y."""
        if floor_height is None:
            if obs.agent_position is None:
                raise GeometryError("observation has no agent_position: pass floor_height")
            floor_height = float(np.asarray(obs.agent_position, dtype=float)[1])
        agent = None if obs.agent_position is None else habitat_to_plane(np.asarray(obs.agent_position, dtype=float))
        return self.integrate(obs.depth, obs.intrinsics, obs.T_world_camera, floor_height, agent,
                              frame_key=obs.extras.get("frame_key"))

    def integrate(self, depth, intrinsics: CameraIntrinsics, T_world_camera, floor_height: float,
                  agent_plane=None, *, frame_key=None) -> UpdateStats:
        """Integrate one depth frame taken by a camera at ``T_world_camera`` (Habitat frame).

        ``agent_plane`` (2,), when given, is appended to the trajectory and its footprint marked free.
        ``frame_key``: what the depth is a function of (the simulator's
        :class:`~evaltool.frame_cache.FrameKey` of a noiseless sparse frame, whose ``T_world_camera``
        is in it): the frame's points and polygon then come from the key's cache when a map with these
        settings took this frame at this floor height before (the same values).
        """
        cfg = self.config
        d = check_depth(depth, intrinsics)
        T = check_pose(T_world_camera, cfg.rotation_tolerance)
        if not np.isfinite(floor_height):
            raise GeometryError(f"floor height {floor_height} is not finite")
        cam = habitat_to_plane(T[:3, 3])

        def product() -> FrameProduct:
            fp = classify_depth(d, intrinsics, T, cfg.min_depth, cfg.max_depth, floor_height, cfg.z_min, cfg.z_max,
                                cfg.stride_for(intrinsics))
            poly = frame_free_space(cam, camera_plane_forward(T), fp, np.deg2rad(cfg.ray_angle_step_deg))
            return FrameProduct(fp.obstacles, poly, fp.counts, fp.obstacle_count, fp.floor_count, fp.overhead,
                                fp.below_floor)

        if frame_key is None:
            fp = product()
        else:
            key = ("map frame", frame_key.key, float(floor_height), float(cfg.min_depth), float(cfg.max_depth),
                   float(cfg.z_min), float(cfg.z_max), cfg.stride_for(intrinsics), float(cfg.ray_angle_step_deg),
                   float(cfg.rotation_tolerance))
            fp = frame_key.cache.get(key, product, kind="map frame")
        poly, obst = fp.polygon, fp.obstacles
        # the extent of what this frame adds (per-axis minima and maxima of 1-D columns)
        extent = [cam[None]]
        if len(obst):
            ox, oy = obst[:, 0], obst[:, 1]
            obst_lo, obst_hi = np.array([ox.min(), oy.min()]), np.array([ox.max(), oy.max()])
            extent += [obst_lo[None], obst_hi[None]]
        if poly is not None:
            extent.append(poly)
        if agent_plane is not None:
            agent_plane = np.asarray(agent_plane, dtype=float).reshape(2)
            extent.append(agent_plane[None] + np.array([[-1.0, -1.0], [1.0, 1.0]]) * cfg.agent_radius)
        box = np.vstack(extent)
        tracked = self.version in (self._cache_version, self._pending_version)
        grew = self.ensure_contains(box.min(axis=0), box.max(axis=0))
        self.floor_height = float(floor_height)

        # free space is drawn in a window around what this frame carves (the whole polygon lies
        # inside the grid after ensure_contains, so the window changes no pixel of the raster)
        touched = _Box.empty()
        if poly is not None:
            pts = np.round(self._to_pixel_coords(poly) * 16).astype(np.int32)
            win = _Box.around_pixels(pts, 16, self.frame.shape)
            sub = np.zeros(win.shape, dtype=np.uint8)
            cv2.fillPoly(sub, [pts - np.array([win.c0 * 16, win.r0 * 16], dtype=np.int32)], 1,
                         lineType=cv2.LINE_8, shift=4)
            np.maximum(self.explored_raw[win.slices], sub, out=self.explored_raw[win.slices])
            touched = touched.union(win)
        if agent_plane is not None:
            self._trajectory.append((float(agent_plane[0]), float(agent_plane[1])))
            c = self.frame.to_cell(agent_plane)
            radius = max(self.config.inflation_cells, 1)
            win = _Box(int(c[0]) - radius - 1, int(c[0]) + radius + 2, int(c[1]) - radius - 1,
                       int(c[1]) + radius + 2).clip(self.frame.shape)
            if not win.is_empty:
                sub = np.zeros(win.shape, dtype=np.uint8)
                cv2.circle(sub, (int(c[1]) - win.c0, int(c[0]) - win.r0), radius, 1, thickness=-1)
                np.maximum(self.explored_raw[win.slices], sub, out=self.explored_raw[win.slices])
                touched = touched.union(win)
        if len(obst):  # the grid holds every point (ensure_contains above)
            flat = self.frame.to_flat(obst)
            _mark_flat(self.hits, flat)
            _mark_flat(self.explored_raw, flat)
        # to_cell is monotone per axis, so the cells' window is that of the points' extent
        hit_box = _Box.empty()
        if len(obst):  # the two corners' cells, each by to_cell's one-point path
            (r0, c0), (r1, c1) = self.frame.to_cell(obst_lo).tolist(), self.frame.to_cell(obst_hi).tolist()
            hit_box = _Box(r0, r1 + 1, c0, c1 + 1)
        self.version += 1
        if tracked and not grew:
            self._dirty_hits = self._dirty_hits.union(hit_box)
            self._dirty_explored = self._dirty_explored.union(touched).union(hit_box)
            self._pending_version = self.version
        else:
            self._pending_version = -1
        if self._box_version == self.version - 1 and not grew:
            self._explored_box = self._explored_box.union(touched).union(hit_box)
            self._box_version = self.version
        return UpdateStats(
            pixels=fp.pixels, obstacle_points=fp.obstacle_points, floor_points=fp.floor_points,
            overhead_points=fp.overhead_points, below_floor_points=fp.below_floor_points,
            free_carved=poly is not None, grew=grew,
        )

    def _to_pixel_coords(self, points_2d) -> np.ndarray:
        """Plane points -> continuous (x=col, y=row) image coordinates with cell centres at integers."""
        q = np.asarray(points_2d, dtype=float)
        f = self.frame
        return np.stack([(q[:, 0] - f.origin[0]) / f.resolution - 0.5, (q[:, 1] - f.origin[1]) / f.resolution - 0.5], axis=1)

    def ensure_contains(self, lo, hi) -> bool:
        """Grow the grid (in chunks of ``grow_chunk``) so the plane box lo..hi lies inside; True if it grew."""
        cfg = self.config
        # one box corner each (2,): the per-frame check is in scalars (numpy calls cost more here)
        lo = np.asarray(lo, dtype=float).reshape(2)
        hi = np.asarray(hi, dtype=float).reshape(2)
        corners = (*lo.tolist(), *hi.tolist())
        if not all(math.isfinite(v) for v in corners):
            raise GeometryError("points to add to the map are not finite")
        # beyond 2**32 cells from the plane origin float64 places a cell to worse than a millionth of
        # its side, and at 1e17 m not at all (the grid would silently collapse to one cell)
        reach = cfg.resolution * 2.0**32
        if not all(abs(v) <= reach for v in corners):
            raise GeometryError(
                f"points to add to the map reach {max(abs(v) for v in corners):.3g} m from the origin, beyond "
                f"{reach:.3g} m (2**32 cells of {cfg.resolution} m), where float64 cannot place a cell; a corrupt pose?"
            )
        if self.frame is None:
            centre = (lo + hi) / 2.0
            half = cfg.initial_size / 2.0
            self.frame = GridFrame.covering(centre - half, centre + half, cfg.resolution)
            self.hits = np.zeros(self.frame.shape, dtype=np.uint8)
            self.explored_raw = np.zeros(self.frame.shape, dtype=np.uint8)
        f = self.frame
        (r0, c0), (r1, c1) = f.to_cell(lo).tolist(), f.to_cell(hi).tolist()  # (row, col)
        need_lo = (max(-r0, 0), max(-c0, 0))
        need_hi = (max(r1 - (f.shape[0] - 1), 0), max(c1 - (f.shape[1] - 1), 0))
        if not any(need_lo + need_hi):
            return False
        chunk = max(int(round(cfg.grow_chunk / cfg.resolution)), 1)
        pad_lo = tuple(-(-n // chunk) * chunk for n in need_lo)
        pad_hi = tuple(-(-n // chunk) * chunk for n in need_hi)
        shape = (f.shape[0] + pad_lo[0] + pad_hi[0], f.shape[1] + pad_lo[1] + pad_hi[1])
        if max(shape) * cfg.resolution > cfg.max_size:
            raise GeometryError(
                f"map would grow to {shape[1] * cfg.resolution:.1f} x {shape[0] * cfg.resolution:.1f} m, beyond "
                f"max_size {cfg.max_size} m (points reach {lo.round(2).tolist()}..{hi.round(2).tolist()}; a corrupt pose?)"
            )
        pads = ((pad_lo[0], pad_hi[0]), (pad_lo[1], pad_hi[1]))
        self.hits = np.pad(self.hits, pads)
        self.explored_raw = np.pad(self.explored_raw, pads)
        origin = (f.origin[0] - pad_lo[1] * f.resolution, f.origin[1] - pad_lo[0] * f.resolution)
        self.frame = GridFrame(origin=origin, resolution=f.resolution, shape=shape)
        self.version += 1
        self._pending_version = -1
        return True

    # --- trajectory and visited candidates -------------------------------------------------------
    def add_trajectory_point(self, plane_xy) -> None:
        p = np.asarray(plane_xy, dtype=float).reshape(2)
        self._trajectory.append((float(p[0]), float(p[1])))

    def mark_visited(self, plane_xy) -> None:
        p = np.asarray(plane_xy, dtype=float).reshape(2)
        self._visited.append((float(p[0]), float(p[1])))

    @property
    def trajectory(self) -> np.ndarray:
        """(N, 2) plane positions of the agent, in order."""
        return np.array(self._trajectory, dtype=float).reshape(-1, 2)

    @property
    def visited(self) -> np.ndarray:
        """(M, 2) plane positions of the candidates already visited."""
        return np.array(self._visited, dtype=float).reshape(-1, 2)

    # --- derived layers ----------------------------------------------------------------------
    def _derived(self, name: str) -> np.ndarray:
        if self.frame is None:
            raise GeometryError("the map is empty: integrate an observation first")
        if self._cache_version != self.version:
            if self._pending_version == self.version and self._work:
                self._update_windows()
            else:
                self._recompute()
            self._dirty_hits = self._dirty_explored = _Box.empty()
            self._pending_version = -1
            self._cache_version = self.version
        return self._cache[name]

    def _closed(self, hits: np.ndarray) -> np.ndarray:
        """B''_t (uint8) of a B_t array: dilation by the ellipse, then closing."""
        cfg = self.config
        b = hits
        if cfg.dilation_kernel > 1:
            b = cv2.dilate(b, ellipse(cfg.dilation_kernel))
        if cfg.closing_kernel > 1:
            b = cv2.morphologyEx(b, cv2.MORPH_CLOSE, ellipse(cfg.closing_kernel))
        return b

    def _inflate(self, b: np.ndarray) -> np.ndarray:
        k = self.config.inflation_cells
        return cv2.dilate(b, disk(k)) if k > 0 else b

    def _recompute(self) -> None:
        """Every derived layer over the whole grid."""
        b = self._closed(self.hits)
        infl = self._inflate(b)
        self._work = {"b": np.array(b, dtype=np.uint8), "infl": np.array(infl, dtype=np.uint8)}
        layers = {k: np.zeros(self.frame.shape, dtype=bool) for k in LAYERS}
        self._cache = {}
        for k, a in layers.items():
            view = a.view()
            view.setflags(write=False)
            self._cache[k] = view
        self._layers = layers
        self._combine(_Box(0, self.frame.shape[0], 0, self.frame.shape[1]))

    def _update_windows(self) -> None:
        """The derived layers recomputed only where this version's updates can change them.

        Dilation, closing and inflation are local operators: a B_t cell changed in window W changes
        B''_t at most ``R = dilation/2 + 2 * closing/2`` cells around W and the inflation
        ``ceil(r_a / rho)`` cells farther. Each is recomputed on its window padded by its own reach
        (plus one cell), and only the window is written back, so every cell equals the whole-grid
        computation (at the grid's edge the padded window ends at the same edge).
        """
        cfg, shape = self.config, self.frame.shape
        reach = (cfg.dilation_kernel // 2) + 2 * (cfg.closing_kernel // 2)
        win = self._dirty_explored
        if not self._dirty_hits.is_empty:
            w_obst = self._dirty_hits.grow(reach, shape)
            src = w_obst.grow(reach + 1, shape)
            b = self._closed(np.ascontiguousarray(self.hits[src.slices]))
            self._work["b"][w_obst.slices] = b[_inner(w_obst, src)]
            k = cfg.inflation_cells
            w_infl = w_obst.grow(k, shape)
            src = w_infl.grow(k + 1, shape)
            infl = self._inflate(np.ascontiguousarray(self._work["b"][src.slices]))
            self._work["infl"][w_infl.slices] = infl[_inner(w_infl, src)]
            win = win.union(w_infl)
        if not win.is_empty:
            self._combine(win)

    def _combine(self, win: _Box) -> None:
        """The boolean layers inside ``win`` from B''_t, its inflation and the raw explored cells."""
        sl = win.slices
        L = self._layers
        obst = self._work["b"][sl].astype(bool)
        infl = self._work["infl"][sl].astype(bool)
        explored = self.explored_raw[sl].astype(bool) | obst
        free = explored & ~obst
        L["obstacles"][sl] = obst
        L["inflated"][sl] = infl
        L["explored"][sl] = explored
        L["free"][sl] = free
        L["navigable"][sl] = free & ~infl
        L["unknown"][sl] = ~explored

    def explored_box(self) -> _Box:
        """The smallest window holding every raw explored cell (every free and navigable cell lies in it)."""
        if self.frame is None:
            raise GeometryError("the map is empty: integrate an observation first")
        if self._box_version != self.version:
            rows = np.flatnonzero(self.explored_raw.any(axis=1))
            cols = np.flatnonzero(self.explored_raw.any(axis=0))
            self._explored_box = (_Box(int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
                                  if rows.size else _Box.empty())
            self._box_version = self.version
        return self._explored_box

    def components(self) -> NavComponents:
        """8-connected components of :attr:`navigable`, labelled once per map version inside the
        explored window (no navigable cell lies outside it)."""
        nav = self.navigable
        comps = self._components
        if comps is None or comps.version != self.version:
            box = self.explored_box()
            if box.is_empty:
                labels = np.zeros((0, 0), dtype=np.int32)
            else:
                labels = cv2.connectedComponents(np.ascontiguousarray(nav[box.slices]).astype(np.uint8), connectivity=8)[1]
            comps = self._components = NavComponents(self.version, box, labels, self.frame.shape)
        return comps

    obstacles = _layer("obstacles", "B''_t: the dilated and closed obstacle map (bool).")
    inflated = _layer("inflated", "B''_t inflated by ceil(r_a / rho) cells (bool).")
    explored = _layer("explored", "Cells swept by depth rays or holding an obstacle (bool).")
    free = _layer("free", "Explored cells that are not obstacles (bool).")
    unknown = _layer("unknown", "Cells never observed (bool).")
    navigable = _layer("navigable", "Free cells outside the inflation: where the agent's centre may go (bool).")

    def habitat_height(self) -> float:
        return 0.0 if self.floor_height is None else self.floor_height
