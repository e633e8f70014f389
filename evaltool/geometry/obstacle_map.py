"""The growable geometric memory M_G: obstacles, free / unknown / explored cells, trajectory, visited candidates.

Two layers are accumulated: ``hits`` (B_t, every cell that ever held an obstacle point) and
``explored`` (cells swept by depth rays, or holding a point). The derived layers follow the paper:
B'_t = B_t dilated by an ellipse, B''_t = closing of B'_t (``obstacles``), then inflation by
ceil(r_a / rho) cells (``inflated``); ``free`` = explored and not an obstacle; ``navigable`` =
free and not inflated. They are recomputed on demand once per map version.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError
from evaltool.geometry.config import MapConfig
from evaltool.geometry.grid import GridFrame
from evaltool.geometry.projection import (
    DepthCounts,
    backproject,
    camera_plane_forward,
    check_depth,
    check_pose,
    free_space_polygon,
)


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
        pixels: the depth pixel counts (valid and each reason for ignoring a pixel).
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
        return self.integrate(obs.depth, obs.intrinsics, obs.T_world_camera, floor_height, agent)

    def integrate(self, depth, intrinsics: CameraIntrinsics, T_world_camera, floor_height: float,
                  agent_plane=None) -> UpdateStats:
        """Integrate one depth frame taken by a camera at ``T_world_camera`` (Habitat frame).

        ``agent_plane`` (2,), when given, is appended to the trajectory and its footprint marked free.
        """
        cfg = self.config
        d = check_depth(depth, intrinsics)
        T = check_pose(T_world_camera, cfg.rotation_tolerance)
        if not np.isfinite(floor_height):
            raise GeometryError(f"floor height {floor_height} is not finite")
        pts, counts = backproject(d, intrinsics, T, cfg.min_depth, cfg.max_depth)
        h = pts[:, 1] - floor_height
        is_obst = (h > cfg.z_min) & (h < cfg.z_max)
        is_floor = np.abs(h) <= cfg.z_min
        plane = habitat_to_plane(pts)
        cam = habitat_to_plane(T[:3, 3])
        poly = free_space_polygon(cam, camera_plane_forward(T), plane, is_obst, is_floor,
                                  np.deg2rad(cfg.ray_angle_step_deg))
        extent = [cam[None], plane[is_obst]]
        if poly is not None:
            extent.append(poly)
        if agent_plane is not None:
            agent_plane = np.asarray(agent_plane, dtype=float).reshape(2)
            extent.append(agent_plane[None] + np.array([[-1.0, -1.0], [1.0, 1.0]]) * cfg.agent_radius)
        box = np.vstack(extent)
        grew = self.ensure_contains(box.min(axis=0), box.max(axis=0))
        self.floor_height = float(floor_height)

        free = np.zeros_like(self.explored_raw)
        if poly is not None:
            px = self._to_pixel_coords(poly)
            cv2.fillPoly(free, [np.round(px * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        if agent_plane is not None:
            self._trajectory.append((float(agent_plane[0]), float(agent_plane[1])))
            c = self.frame.to_cell(agent_plane)
            cv2.circle(free, (int(c[1]), int(c[0])), max(self.config.inflation_cells, 1), 1, thickness=-1)
        cells = self.frame.to_cell(plane[is_obst])
        self.hits[cells[:, 0], cells[:, 1]] = 1
        np.maximum(self.explored_raw, free, out=self.explored_raw)
        self.explored_raw[cells[:, 0], cells[:, 1]] = 1
        self.version += 1
        return UpdateStats(
            pixels=counts, obstacle_points=int(is_obst.sum()), floor_points=int(is_floor.sum()),
            overhead_points=int((h >= cfg.z_max).sum()), below_floor_points=int((h < -cfg.z_min).sum()),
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
        lo = np.asarray(lo, dtype=float)
        hi = np.asarray(hi, dtype=float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise GeometryError("points to add to the map are not finite")
        if self.frame is None:
            centre = (lo + hi) / 2.0
            half = cfg.initial_size / 2.0
            self.frame = GridFrame.covering(centre - half, centre + half, cfg.resolution)
            self.hits = np.zeros(self.frame.shape, dtype=np.uint8)
            self.explored_raw = np.zeros(self.frame.shape, dtype=np.uint8)
        f = self.frame
        chunk = max(int(round(cfg.grow_chunk / cfg.resolution)), 1)
        c_lo = f.to_cell(lo)  # (row, col)
        c_hi = f.to_cell(hi)
        need_lo = np.maximum(-c_lo, 0)
        need_hi = np.maximum(c_hi - (np.array(f.shape) - 1), 0)
        if not (need_lo.any() or need_hi.any()):
            return False
        pad_lo = -(-need_lo // chunk) * chunk
        pad_hi = -(-need_hi // chunk) * chunk
        shape = (f.shape[0] + int(pad_lo[0] + pad_hi[0]), f.shape[1] + int(pad_lo[1] + pad_hi[1]))
        if max(shape) * cfg.resolution > cfg.max_size:
            raise GeometryError(
                f"map would grow to {shape[1] * cfg.resolution:.1f} x {shape[0] * cfg.resolution:.1f} m, beyond "
                f"max_size {cfg.max_size} m (points reach {lo.round(2).tolist()}..{hi.round(2).tolist()}; a corrupt pose?)"
            )
        pads = ((int(pad_lo[0]), int(pad_hi[0])), (int(pad_lo[1]), int(pad_hi[1])))
        self.hits = np.pad(self.hits, pads)
        self.explored_raw = np.pad(self.explored_raw, pads)
        origin = (f.origin[0] - int(pad_lo[1]) * f.resolution, f.origin[1] - int(pad_lo[0]) * f.resolution)
        self.frame = GridFrame(origin=origin, resolution=f.resolution, shape=shape)
        self.version += 1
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
            cfg = self.config
            b = self.hits
            if cfg.dilation_kernel > 1:
                b = cv2.dilate(b, ellipse(cfg.dilation_kernel))
            if cfg.closing_kernel > 1:
                b = cv2.morphologyEx(b, cv2.MORPH_CLOSE, ellipse(cfg.closing_kernel))
            infl = cv2.dilate(b, disk(cfg.inflation_cells)) if cfg.inflation_cells > 0 else b
            obstacles = b.astype(bool)
            explored = self.explored_raw.astype(bool) | obstacles
            free = explored & ~obstacles
            self._cache = {
                "obstacles": obstacles, "inflated": infl.astype(bool), "explored": explored,
                "free": free, "navigable": free & ~infl.astype(bool), "unknown": ~explored,
            }
            self._cache_version = self.version
        return self._cache[name]

    obstacles = _layer("obstacles", "B''_t: the dilated and closed obstacle map (bool).")
    inflated = _layer("inflated", "B''_t inflated by ceil(r_a / rho) cells (bool).")
    explored = _layer("explored", "Cells swept by depth rays or holding an obstacle (bool).")
    free = _layer("free", "Explored cells that are not obstacles (bool).")
    unknown = _layer("unknown", "Cells never observed (bool).")
    navigable = _layer("navigable", "Free cells outside the inflation: where the agent's centre may go (bool).")

    def habitat_height(self) -> float:
        return 0.0 if self.floor_height is None else self.floor_height
