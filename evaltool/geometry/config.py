"""Configuration of the geometric memory, the candidate generators and the path follower.

Values the paper states are marked (paper); the others are ours, chosen as documented in
``docs/geometry.md``. Every field carries its unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from evaltool.errors import ConfigError


def _require(cond: bool, name: str, value, expected: str) -> None:
    if not cond:
        raise ConfigError(f"{name} = {value!r}: expected {expected}")


@dataclass(frozen=True)
class MapConfig:
    """The BEV obstacle map M_G.

    Attributes:
        resolution: rho, cell side (m). Default 0.05 m.
        z_min: points higher than this above the floor (m) are obstacle candidates; lower ones are floor.
        z_max: points lower than this above the floor (m) are obstacles; higher ones pass over the agent
            (set to the agent height: 1.5 m for R2R-CE, 0.88 m for RxR-CE).
        dilation_kernel: side (cells, odd, 1 = none) of the ellipse that dilates B_t into B'_t.
        closing_kernel: side (cells, odd, 1 = none) of the ellipse K_c that closes B'_t into B''_t.
        agent_radius: r_a (m); obstacles are inflated by ceil(r_a / rho) cells (paper: 0.1 m).
        min_depth: depth (m) below which a pixel is ignored (too close / invalid).
        max_depth: depth (m) at or beyond which a pixel is a no-return and ignored (sensor range).
        ray_angle_step_deg: width (degrees) of the bearing bins that carve free space along depth rays.
        initial_size: side (m) of the square map created around the first camera position.
        grow_chunk: the map grows by whole multiples of this (m) on a side that an update leaves.
        max_size: largest side (m) the map may reach; a larger request (a corrupt pose) is an error.
        rotation_tolerance: largest entry of |R^T R - I| (unitless) accepted in a camera pose.
        depth_stride: the map uses every ``depth_stride``-th depth pixel along both image axes
            (pixels, 1 = all), or ``"auto"`` (the default): the stride that leaves about two samples
            per cell across at ``max_depth`` (:meth:`stride_for`). With 5 cm cells that is 1 for
            R2R-CE's camera (256 pixels, 90 degrees, 10 m: pixels already 7.8 cm apart at 10 m)
            and 2 for RxR-CE's (640 x 480, 79 degrees, 5 m: 1.3 cm apart, 2.6 cm at stride 2).
            A larger stride is about 1 / stride^2 of the projection work but changes the map,
            hence the run (docs/performance.md has the measurement behind "two samples").
    """

    resolution: float = 0.05
    z_min: float = 0.15
    z_max: float = 1.5
    dilation_kernel: int = 3
    closing_kernel: int = 5
    agent_radius: float = 0.1
    min_depth: float = 0.05
    max_depth: float = 10.0
    ray_angle_step_deg: float = 0.5
    initial_size: float = 8.0
    grow_chunk: float = 4.0
    max_size: float = 400.0
    rotation_tolerance: float = 1e-3
    depth_stride: int | str = "auto"

    def __post_init__(self) -> None:
        _require(self.resolution > 0, "resolution", self.resolution, "> 0 m")
        _require(self.z_max > self.z_min, "z_max", self.z_max, f"> z_min ({self.z_min} m)")
        for name in ("dilation_kernel", "closing_kernel"):
            k = getattr(self, name)
            _require(isinstance(k, int) and k >= 1 and k % 2 == 1, name, k, "an odd integer >= 1 (cells)")
        _require(self.agent_radius >= 0, "agent_radius", self.agent_radius, ">= 0 m")
        _require(0 <= self.min_depth < self.max_depth, "max_depth", self.max_depth, f"> min_depth ({self.min_depth} m)")
        _require(0 < self.ray_angle_step_deg <= 10, "ray_angle_step_deg", self.ray_angle_step_deg, "in (0, 10] degrees")
        _require(self.grow_chunk >= self.resolution, "grow_chunk", self.grow_chunk, ">= resolution")
        _require(self.initial_size >= self.resolution, "initial_size", self.initial_size, ">= resolution")
        _require(self.max_size >= self.initial_size, "max_size", self.max_size, ">= initial_size")
        _require(self.depth_stride == "auto" or (isinstance(self.depth_stride, int) and not isinstance(self.depth_stride, bool)
                                                 and self.depth_stride >= 1),
                 "depth_stride", self.depth_stride, '"auto" or an integer >= 1 (pixels)')

    def stride_for(self, intrinsics) -> int:
        """The pixel stride the map uses for frames of ``intrinsics``: ``depth_stride``, or for
        ``"auto"`` resolution * f / (2 * max_depth) rounded to the nearest integer, at least 1 (f:
        the smaller focal length in pixels): about two samples per cell across at the far end of
        the range. Fewer leave gaps in walls seen at a grazing angle: on 20 gen-rxr episodes,
        stride 3 (1.2 samples per cell at 5 m) doubled the collisions that strides 1 and 2 had."""
        if self.depth_stride != "auto":
            return int(self.depth_stride)
        f = min(float(intrinsics.fx), float(intrinsics.fy))
        k = int(math.floor(self.resolution * f / (2.0 * self.max_depth) + 0.5))
        return max(1, k)

    @property
    def inflation_cells(self) -> int:
        """ceil(r_a / rho), the inflation radius in cells."""
        return int(math.ceil(self.agent_radius / self.resolution - 1e-9))


@dataclass(frozen=True)
class CandidateConfig:
    """Frontier and local directional candidates.

    Attributes:
        local_distance: d_l (m), distance of the local candidates from the agent.
        local_angle_deg: phi (degrees), offset of local-left / local-right from the heading.
        min_frontier_size: frontier components with fewer than ceil(this / rho) cells are dropped (m).
        frontier_clearance: a frontier's representative prefers cells at least this far (m) from the
            nearest (non-inflated) obstacle; the clearest cell is used when none is that far.
        max_projection: a local candidate moved farther than this (m) to reach a free connected cell is dropped.
        min_local_distance: a local candidate closer than this (m) to the agent after projection is dropped.
        visited_radius: a candidate within this (m) of a visited candidate is flagged ``visited``.
        id_match_radius: a candidate keeps the id of a previous decision's same-kind candidate within
            this distance (m).
        snap_radius: when the agent's own cell is not navigable (inside the inflation), the nearest
            navigable cell within this distance (m) stands for it.
    """

    local_distance: float = 1.5
    local_angle_deg: float = 45.0
    min_frontier_size: float = 0.5
    frontier_clearance: float = 0.2
    max_projection: float = 1.0
    min_local_distance: float = 0.5
    visited_radius: float = 0.5
    id_match_radius: float = 0.5
    snap_radius: float = 0.5

    def __post_init__(self) -> None:
        _require(self.local_distance > 0, "local_distance", self.local_distance, "> 0 m")
        _require(0 < self.local_angle_deg <= 180, "local_angle_deg", self.local_angle_deg, "in (0, 180] degrees")
        for name in ("min_frontier_size", "frontier_clearance", "max_projection", "min_local_distance",
                     "visited_radius", "id_match_radius", "snap_radius"):
            _require(getattr(self, name) >= 0, name, getattr(self, name), ">= 0 m")


@dataclass(frozen=True)
class FollowerConfig:
    """Turning an A* path into discrete actions of a task preset.

    Attributes:
        forward_step: length (m) of one FORWARD action (VLN-CE: 0.25 m).
        turn_angle_deg: angle (degrees) of one LEFT / RIGHT action (R2R-CE 15, RxR-CE 30).
        arrival_radius: the target counts as reached within this planar distance (m).
        lookahead: the follower steers toward the path point this far (m) ahead of the agent.
        max_actions: actions allowed for one target before giving up (count).
        stuck_limit: consecutive FORWARD actions that move the agent less than a quarter step before
            giving up (count).
        snap_radius: start and goal cells outside the passable map are moved to the nearest passable
            cell within this distance (m); farther is unreachable.
    """

    forward_step: float = 0.25
    turn_angle_deg: float = 15.0
    arrival_radius: float = 0.25
    lookahead: float = 0.5
    max_actions: int = 500
    stuck_limit: int = 3
    snap_radius: float = 0.5

    def __post_init__(self) -> None:
        _require(self.forward_step > 0, "forward_step", self.forward_step, "> 0 m")
        _require(0 < self.turn_angle_deg < 180, "turn_angle_deg", self.turn_angle_deg, "in (0, 180) degrees")
        _require(self.arrival_radius > 0, "arrival_radius", self.arrival_radius, "> 0 m")
        _require(self.max_actions >= 1, "max_actions", self.max_actions, ">= 1")
        _require(self.stuck_limit >= 1, "stuck_limit", self.stuck_limit, ">= 1")

    @classmethod
    def from_preset(cls, preset, **overrides) -> FollowerConfig:
        """The follower for a task preset: anything with ``forward_step`` (m) and ``turn_angle_deg``
        (degrees), e.g. ``evaltool.sim.presets.get_preset("r2r")``; other fields from ``overrides``."""
        try:
            step, turn = float(preset.forward_step), float(preset.turn_angle_deg)
        except AttributeError as exc:
            raise ConfigError(f"action preset {preset!r} has no forward_step / turn_angle_deg") from exc
        return cls(forward_step=step, turn_angle_deg=turn, **overrides)
