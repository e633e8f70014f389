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

import cv2
import numpy as np

from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError
from evaltool.geometry.cell_window import Box, NavComponents, inner, mark_flat
from evaltool.geometry.config import MapConfig
from evaltool.geometry.frame_product import frame_product
from evaltool.geometry.grid import GridFrame
from evaltool.geometry.projection import DepthCounts, check_depth, check_pose

__all__ = ["LAYERS", "NavComponents", "ObstacleMap", "UpdateStats", "disk", "ellipse"]


def _corners(obst: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The per-axis minima and maxima (each (2,)) of (N, 2) points, from 1-D columns; ``None`` for none."""
    if not len(obst):
        return None
    ox, oy = obst[:, 0], obst[:, 1]
    return np.array([ox.min(), oy.min()]), np.array([ox.max(), oy.max()])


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


LAYERS = ("obstacles", "inflated", "explored", "free", "navigable", "unknown")


def _layer(name: str, doc: str) -> property:
    """A read-only derived layer of :class:`ObstacleMap` (recomputed once per map version)."""
    return property(lambda self: self._derived(name), doc=doc)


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
        self._dirty_hits = Box.empty()
        self._dirty_explored = Box.empty()
        self._explored_box: Box | None = None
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
        fp = frame_product(d, intrinsics, T, cam, floor_height, cfg, frame_key)
        poly, obst = fp.polygon, fp.obstacles
        corners = _corners(obst)
        if agent_plane is not None:
            agent_plane = np.asarray(agent_plane, dtype=float).reshape(2)
        tracked = self.version in (self._cache_version, self._pending_version)
        grew = self._grow_for(cam, corners, poly, agent_plane)
        self.floor_height = float(floor_height)
        touched = self._carve(poly).union(self._mark_agent(agent_plane))
        hit_box = self._mark_hits(obst, corners)
        self.version += 1
        self._track(tracked, grew, hit_box, touched)
        return UpdateStats(
            pixels=fp.pixels, obstacle_points=fp.obstacle_points, floor_points=fp.floor_points,
            overhead_points=fp.overhead_points, below_floor_points=fp.below_floor_points,
            free_carved=poly is not None, grew=grew,
        )

    def _grow_for(self, cam: np.ndarray, corners, poly, agent_plane) -> bool:
        """Grow the grid to hold what a frame adds: the camera, its points' extent (``corners``), its
        free-space polygon and the agent's footprint; whether it grew."""
        extent = [cam[None]]
        if corners is not None:
            extent += [corners[0][None], corners[1][None]]
        if poly is not None:
            extent.append(poly)
        if agent_plane is not None:
            extent.append(agent_plane[None] + np.array([[-1.0, -1.0], [1.0, 1.0]]) * self.config.agent_radius)
        box = np.vstack(extent)
        return self.ensure_contains(box.min(axis=0), box.max(axis=0))

    def _carve(self, poly) -> Box:
        """Mark a frame's free-space polygon explored; the window drawn. The polygon is drawn in a window
        around it (the whole polygon lies inside the grid after ``ensure_contains``, so the window
        changes no pixel of the raster)."""
        if poly is None:
            return Box.empty()
        pts = np.round(self._to_pixel_coords(poly) * 16).astype(np.int32)
        win = Box.around_pixels(pts, 16, self.frame.shape)
        sub = np.zeros(win.shape, dtype=np.uint8)
        cv2.fillPoly(sub, [pts - np.array([win.c0 * 16, win.r0 * 16], dtype=np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        np.maximum(self.explored_raw[win.slices], sub, out=self.explored_raw[win.slices])
        return win

    def _mark_agent(self, agent_plane) -> Box:
        """Append the agent's position to the trajectory and mark its footprint explored; the window drawn."""
        if agent_plane is None:
            return Box.empty()
        self._trajectory.append((float(agent_plane[0]), float(agent_plane[1])))
        c = self.frame.to_cell(agent_plane)
        radius = max(self.config.inflation_cells, 1)
        win = Box(int(c[0]) - radius - 1, int(c[0]) + radius + 2, int(c[1]) - radius - 1,
                  int(c[1]) + radius + 2).clip(self.frame.shape)
        if win.is_empty:
            return Box.empty()
        sub = np.zeros(win.shape, dtype=np.uint8)
        cv2.circle(sub, (int(c[1]) - win.c0, int(c[0]) - win.r0), radius, 1, thickness=-1)
        np.maximum(self.explored_raw[win.slices], sub, out=self.explored_raw[win.slices])
        return win

    def _mark_hits(self, obst: np.ndarray, corners) -> Box:
        """Mark a frame's obstacle points in B_t and explored (the grid holds every point after
        ``ensure_contains``); the cells' window."""
        if corners is None:
            return Box.empty()
        flat = self.frame.to_flat(obst)
        mark_flat(self.hits, flat)
        mark_flat(self.explored_raw, flat)
        # to_cell is monotone per axis, so the cells' window is that of the points' extent: the two
        # corners' cells, each by to_cell's one-point path
        (r0, c0), (r1, c1) = self.frame.to_cell(corners[0]).tolist(), self.frame.to_cell(corners[1]).tolist()
        return Box(r0, r1 + 1, c0, c1 + 1)

    def _track(self, tracked: bool, grew: bool, hit_box: Box, touched: Box) -> None:
        """After an update: the windows the derived layers must be recomputed in (only those when they
        were ``tracked`` before it and the grid did not grow; else everything), and the explored box."""
        if tracked and not grew:
            self._dirty_hits = self._dirty_hits.union(hit_box)
            self._dirty_explored = self._dirty_explored.union(touched).union(hit_box)
            self._pending_version = self.version
        else:
            self._pending_version = -1
        if self._box_version == self.version - 1 and not grew:
            self._explored_box = self._explored_box.union(touched).union(hit_box)
            self._box_version = self.version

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
            self._dirty_hits = self._dirty_explored = Box.empty()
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
        self._combine(Box(0, self.frame.shape[0], 0, self.frame.shape[1]))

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
            self._work["b"][w_obst.slices] = b[inner(w_obst, src)]
            k = cfg.inflation_cells
            w_infl = w_obst.grow(k, shape)
            src = w_infl.grow(k + 1, shape)
            infl = self._inflate(np.ascontiguousarray(self._work["b"][src.slices]))
            self._work["infl"][w_infl.slices] = infl[inner(w_infl, src)]
            win = win.union(w_infl)
        if not win.is_empty:
            self._combine(win)

    def _combine(self, win: Box) -> None:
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

    def explored_box(self) -> Box:
        """The smallest window holding every raw explored cell (every free and navigable cell lies in it)."""
        if self.frame is None:
            raise GeometryError("the map is empty: integrate an observation first")
        if self._box_version != self.version:
            rows = np.flatnonzero(self.explored_raw.any(axis=1))
            cols = np.flatnonzero(self.explored_raw.any(axis=0))
            self._explored_box = (Box(int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
                                  if rows.size else Box.empty())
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
