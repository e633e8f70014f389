"""Navigable space of a scene: floor cells where the agent's footprint fits, on a BEV grid.

Built with vectorized work on the open3d ray caster, per floor level ``f`` (from
``Scene.floor_heights``; the floor of the start):

1. floor: a ray cast down from ``f + step_height`` over every cell centre must first hit an
   up-facing walkable surface (``n_y >= cos(max_slope)``; the bottom face of a solid does not
   count) no lower than ``f - floor_tolerance``;
2. obstacles in the slab ``f + step_height .. f + agent_height``: a ray cast up from the slab's
   bottom that hits before its top (anything with a horizontal extent: furniture, overhangs), and,
   at levels every ``wall_sample_spacing``, two horizontal rays spanning the cell along X2 and Y2
   (vertical surfaces such as single-sided wall quads, which vertical rays cannot see);
3. free = floor and not obstacle; eroded by the agent radius as the agent's map inflates obstacles:
   a cell is kept when every non-free cell centre is farther than ``ceil(r / rho)`` cells
   (``cv2.distanceTransform``, exact L2); the grid border counts as non-free;
4. the 4-connected component of the start (or the largest one); 4-connectivity is what an
   8-connected move set without corner cutting can reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from evaltool.data.pose import habitat_to_plane, plane_to_habitat
from evaltool.errors import ConfigError, SceneError, SimulationError
from evaltool.geometry.grid import GridFrame
from evaltool.scenes.scene import Scene
from evaltool.sim.meshcheck import scene_label
from evaltool.sim.raycast import RayCaster


@dataclass(frozen=True)
class NavigableConfig:
    """How the navigable map is built.

    Attributes:
        agent_radius: footprint radius (m).
        agent_height: agent height (m); obstacles up to this height above the floor block it.
        resolution: cell side rho (m).
        step_height: obstacles lower than this above the floor are stepped over (m).
        floor_tolerance: a floor hit may lie this far below the floor level (m).
        max_slope_deg: steepest walkable surface (degrees from horizontal).
        wall_sample_spacing: vertical spacing of the horizontal wall-probing rays (m).
        start_floor_tolerance: the start may lie this far below a floor level and still stand on it (m).
        connectivity: neighbourhood of the geodesic grid graph: 8 (king moves) or 16 (plus knight
            moves, which cut the worst-case overestimate of a straight line from 8.2 % to 2.8 %).
    """

    agent_radius: float = 0.1
    agent_height: float = 1.5
    resolution: float = 0.05
    step_height: float = 0.1
    floor_tolerance: float = 0.2
    max_slope_deg: float = 30.0
    wall_sample_spacing: float = 0.1
    start_floor_tolerance: float = 0.5
    connectivity: int = 16

    def __post_init__(self):
        if self.resolution <= 0 or self.agent_radius < 0 or self.agent_height <= self.step_height:
            raise ConfigError(f"invalid navigable-map config {self}")
        if self.connectivity not in (8, 16):
            raise ConfigError(f"connectivity must be 8 or 16, got {self.connectivity}")


@dataclass(eq=False)
class NavigableMap:
    """Navigable cells of one floor of one scene.

    Attributes:
        grid: (rows, cols) bool, navigable cells of the kept component.
        frame: where the grid lies on the plane (X2 = -z, Y2 = -x).
        floor_height: the floor level (m, Habitat y).
        scene_id: the scene it was built from.
        config: the build parameters.
        all_components: (rows, cols) bool, navigable cells of every component (``grid`` is one of them
            unless the map was built with ``connected=False``).
    """

    grid: np.ndarray
    frame: GridFrame
    floor_height: float
    scene_id: str = ""
    config: NavigableConfig = field(default_factory=NavigableConfig)
    all_components: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def area(self) -> float:
        """Navigable area (m^2)."""
        return float(self.grid.sum()) * self.frame.resolution**2

    def cells_of(self, points_habitat) -> np.ndarray:
        """(..., 3) Habitat points -> (..., 2) ``(row, col)`` (may lie outside the grid)."""
        return self.frame.to_cell(habitat_to_plane(points_habitat))

    def is_navigable(self, points_habitat) -> np.ndarray:
        """(...,) bool: the cell under each point (plane position; height ignored) is navigable."""
        return self.is_navigable_plane(habitat_to_plane(points_habitat))

    def is_navigable_plane(self, points_2d) -> np.ndarray:
        """(...,) bool for (..., 2) plane points."""
        cells = self.frame.to_cell(points_2d)
        rows, cols = self.clip_cells(cells)
        return self.frame.contains(cells) & self.grid[rows, cols]

    def clip_cells(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of (..., 2) cells clamped into the grid."""
        rows = np.clip(cells[..., 0], 0, self.frame.shape[0] - 1)
        cols = np.clip(cells[..., 1], 0, self.frame.shape[1] - 1)
        return rows, cols

    def nearest_cells(self, points_habitat) -> np.ndarray:
        """(..., 2) ``(row, col)`` of the navigable cell nearest to each point's cell."""
        index = self._cache.get("nearest")
        if index is None:
            from scipy.ndimage import distance_transform_edt

            _, index = distance_transform_edt(~self.grid, return_indices=True)
            self._cache["nearest"] = index
        rows, cols = self.clip_cells(self.cells_of(points_habitat))
        return np.stack([index[0][rows, cols], index[1][rows, cols]], axis=-1)

    def snap(self, point_habitat) -> np.ndarray:
        """The centre of the navigable cell nearest to the point, at floor height ((3,) or (..., 3))."""
        return self.cell_centers(self.nearest_cells(point_habitat))

    def cell_centers(self, cells) -> np.ndarray:
        """(..., 2) ``(row, col)`` -> (..., 3) Habitat cell centres at floor height."""
        return plane_to_habitat(self.frame.to_plane(cells), self.floor_height)

    def component_map(self, point_habitat) -> NavigableMap:
        """The map of the connected component containing ``point_habitat`` (from ``all_components``);
        cached per component, so its distance fields are shared. :class:`SimulationError` when the
        point is not navigable."""
        base = self.grid if self.all_components is None else self.all_components
        labels = self._cache.get("labels")
        if labels is None:
            import cv2

            labels = cv2.connectedComponents(base.astype(np.uint8), connectivity=4)[1]
            self._cache["labels"] = labels
        r, c = (int(v) for v in self.cells_of(np.asarray(point_habitat, dtype=float)))
        if not (0 <= r < base.shape[0] and 0 <= c < base.shape[1]) or not base[r, c]:
            raise SimulationError(
                f"point {np.round(np.asarray(point_habitat, dtype=float), 3).tolist()} is outside navigable space",
                path=self.scene_id,
            )
        maps = self._cache.setdefault("components", {})
        label = int(labels[r, c])
        if label not in maps:
            maps[label] = NavigableMap(labels == label, self.frame, self.floor_height, self.scene_id, self.config, base)
        return maps[label]


def compute_navigable_map(
    scene: Scene,
    agent_radius: float = 0.1,
    agent_height: float = 1.5,
    resolution: float = 0.05,
    start=None,
    *,
    connected: bool = True,
    config: NavigableConfig | None = None,
    caster=None,
) -> NavigableMap:
    """The navigable map of ``scene`` for an agent of ``agent_radius`` x ``agent_height`` (m).

    ``start`` (Habitat point) picks the floor (the highest level at most ``start_floor_tolerance``
    above it) and the component (the one containing it; :class:`SimulationError` when the start is
    not navigable); without a start: the lowest floor and the largest component. ``connected=False``
    keeps every component. ``config`` overrides the three size arguments and sets the rest;
    ``caster`` reuses a :class:`~evaltool.sim.raycast.RayCaster` of the scene.
    """
    if config is None:
        config = NavigableConfig(agent_radius=agent_radius, agent_height=agent_height, resolution=resolution)
    floor = floor_of(scene, start, config)
    base = compute_floor_map(scene, floor, config, caster=caster)
    return select_component(base, start, connected=connected, where=scene_label(scene))


def compute_floor_map(scene: Scene, floor: float, config: NavigableConfig, *, caster=None) -> NavigableMap:
    """Every navigable component of one floor level (``grid`` = ``all_components``): the part of
    :func:`compute_navigable_map` that depends on the scene and the floor only (what
    :mod:`evaltool.sim.scene_cache` keeps)."""
    where = scene_label(scene)
    if caster is None:
        caster = RayCaster(scene)
    frame = _frame_of(scene, config.resolution)
    floor_mask = _floor_cells(caster, frame, floor, config)
    if not floor_mask.any():
        raise SceneError(f"no floor surface found at floor level y={floor:.3f} m", path=where)
    free = floor_mask & ~_obstacle_cells(caster, frame, floor, config, floor_mask)
    navigable = _erode(free, config.agent_radius / config.resolution)
    if not navigable.any():
        raise SceneError(
            f"no navigable cell at floor y={floor:.3f} m for radius {config.agent_radius} m, height "
            f"{config.agent_height} m ({int(floor_mask.sum())} floor cells, {int(free.sum())} free before erosion)",
            path=where,
        )
    return NavigableMap(navigable, frame, floor, scene.scene_id, config, navigable)


def select_component(base: NavigableMap, start=None, *, connected: bool = True, where: str | None = None) -> NavigableMap:
    """What :func:`compute_navigable_map` returns from a floor's map: ``base`` itself
    (``connected=False``), the largest component (no start), or the start's component
    (:class:`SimulationError` naming ``where`` when the start is not navigable)."""
    if not connected:
        return base
    navigable, frame, floor, config = base.grid, base.frame, base.floor_height, base.config
    if start is None:
        return NavigableMap(_largest_component(navigable), frame, floor, base.scene_id, config, navigable)
    if not bool(base.is_navigable(np.asarray(start, dtype=float))):
        raise SimulationError(
            f"start {np.round(np.asarray(start, dtype=float), 3).tolist()} is outside navigable space",
            path=where or base.scene_id,
        )
    return base.component_map(start)


def floor_of(scene: Scene, start=None, config: NavigableConfig | None = None) -> float:
    """The floor level a map for ``start`` is built on: the highest of ``scene.floor_heights`` at most
    ``config.start_floor_tolerance`` above the start (the lowest without a start)."""
    config = config or NavigableConfig()
    where = scene_label(scene)
    floors = sorted(float(h) for h in scene.floor_heights)
    if not floors:
        raise SceneError("the scene has no floor levels (Scene.floor_heights is empty)", path=where)
    if start is None:
        return floors[0]
    y = float(np.asarray(start, dtype=float)[1])
    below = [h for h in floors if h <= y + config.start_floor_tolerance]
    if not below:
        raise SimulationError(
            f"start {np.round(start, 3).tolist()} lies below every floor level {floors}", path=where
        )
    return below[-1]


def _frame_of(scene: Scene, resolution: float) -> GridFrame:
    plane = habitat_to_plane(scene.vertices)
    return GridFrame.covering(plane.min(axis=0), plane.max(axis=0), resolution, margin=resolution)


def _cell_points(frame: GridFrame, height: float) -> np.ndarray:
    rows, cols = np.indices(frame.shape)
    return plane_to_habitat(frame.to_plane(np.stack([rows, cols], axis=-1)), height).reshape(-1, 3)


def _floor_cells(caster, frame: GridFrame, floor: float, cfg: NavigableConfig) -> np.ndarray:
    origins = _cell_points(frame, floor + cfg.step_height)
    t, normals = caster.hit_with_normals(origins, np.array([0.0, -1.0, 0.0]))
    walkable = normals[:, 1] >= math.cos(math.radians(cfg.max_slope_deg))
    ok = np.isfinite(t) & (t <= cfg.step_height + cfg.floor_tolerance) & walkable
    return ok.reshape(frame.shape)


def _obstacle_cells(caster, frame: GridFrame, floor: float, cfg: NavigableConfig, where: np.ndarray) -> np.ndarray:
    flat = where.reshape(-1)
    centres = _cell_points(frame, 0.0)[flat]
    slab = cfg.agent_height - cfg.step_height
    hit = np.zeros(len(centres), dtype=bool)
    up = centres + np.array([0.0, floor + cfg.step_height, 0.0])
    hit |= caster.hit_distance(up, np.array([0.0, 1.0, 0.0])) <= slab
    rho = frame.resolution
    n_levels = max(2, int(math.ceil(slab / cfg.wall_sample_spacing)) + 1)
    # plane axes in Habitat: +X2 = -z, +Y2 = -x; each ray spans the whole cell along its axis
    axes = (np.array([0.0, 0.0, -1.0]), np.array([-1.0, 0.0, 0.0]))
    for level in np.linspace(floor + cfg.step_height, floor + cfg.agent_height, n_levels):
        base = centres + np.array([0.0, level, 0.0])
        for axis in axes:
            hit |= caster.hit_distance(base - 0.5 * rho * axis, axis) <= rho
    out = np.zeros(flat.shape, dtype=bool)
    out[flat] = hit
    return out.reshape(frame.shape)


def _erode(free: np.ndarray, radius_cells: float) -> np.ndarray:
    import cv2

    k = math.ceil(radius_cells - 1e-9)
    if k <= 0:
        return free.copy()
    padded = np.pad(free, 1).astype(np.uint8)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    return dist > k


def _largest_component(mask: np.ndarray) -> np.ndarray:
    import cv2

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    if n <= 1:
        return mask.copy()
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best
