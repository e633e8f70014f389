"""Synthetic inputs for the geometry tests: 2.5-D wall layouts, their exact depth images and grids.

A layout is a set of axis-aligned wall boxes on the plane (X2, Y2), each a full-height prism from
the floor (y = 0) to the ceiling. Depth is computed analytically per pixel (ray vs. floor, ceiling
and box slabs), independently of the package's own back-projection.
"""

from __future__ import annotations

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.data.pose import camera_pose_habitat, plane_to_habitat
from evaltool.geometry.grid import GridFrame

CAMERA_HEIGHT = 1.25
CEILING = 2.5


def depth_image(walls, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray, ceiling: float = CEILING,
                max_depth: float = 10.0) -> np.ndarray:
    """(H, W) float32 planar z-depth of the layout; no hit within ``max_depth`` gives ``max_depth``."""
    u = (np.arange(intrinsics.width) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) + 0.5 - intrinsics.cy) / intrinsics.fy
    uu, vv = np.meshgrid(u, v)
    rays_cam = np.stack([uu, vv, np.ones_like(uu)], axis=-1)  # z = 1: t is z-depth
    R, o = T_world_camera[:3, :3], T_world_camera[:3, 3]
    d = rays_cam @ R.T
    t = np.full(uu.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for y_plane in (0.0, ceiling):
            tp = (y_plane - o[1]) / d[..., 1]
            t = np.where((tp > 1e-9) & (tp < t), tp, t)
        # walls: box [x2a, x2b] x [y2a, y2b] on the plane -> Habitat z in [-x2b, -x2a], x in [-y2b, -y2a]
        for x2a, y2a, x2b, y2b in walls:
            lo = np.array([-y2b, 0.0, -x2b])
            hi = np.array([-y2a, ceiling, -x2a])
            t1 = (lo - o) / d
            t2 = (hi - o) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (tmax >= tmin) & (tmin > 1e-9)
            t = np.where(hit & (tmin < t), tmin, t)
    return np.minimum(t, max_depth).astype(np.float32)


def walls_grid(walls, frame: GridFrame) -> np.ndarray:
    """Bool grid of the cells whose centre lies inside a wall box."""
    rr, cc = np.meshgrid(np.arange(frame.shape[0]), np.arange(frame.shape[1]), indexing="ij")
    p = frame.to_plane(np.stack([rr, cc], axis=-1))
    out = np.zeros(frame.shape, dtype=bool)
    for x2a, y2a, x2b, y2b in walls:
        out |= (p[..., 0] >= x2a) & (p[..., 0] <= x2b) & (p[..., 1] >= y2a) & (p[..., 1] <= y2b)
    return out


def box_walls(x0, y0, x1, y1, t=0.2):
    """Four walls of thickness ``t`` enclosing the plane box x0..x1, y0..y1 (inner faces on the box)."""
    return [(x0 - t, y0 - t, x1 + t, y0), (x0 - t, y1, x1 + t, y1 + t), (x0 - t, y0, x0, y1), (x1, y0, x1 + t, y1)]


def scan(omap, walls, agent_plane, headings, intrinsics=None, camera_height=CAMERA_HEIGHT):
    """Integrate one frame per heading (radians) from ``agent_plane``; returns the last UpdateStats."""
    K = intrinsics or CameraIntrinsics.from_hfov(90.0, 256, 256)
    pos = plane_to_habitat(np.asarray(agent_plane, dtype=float), 0.0)
    stats = None
    for th in headings:
        T = camera_pose_habitat(pos + np.array([0.0, camera_height, 0.0]), th)
        stats = omap.integrate(depth_image(walls, K, T), K, T, 0.0, agent_plane)
    return stats


def look_around(n: int = 4):
    return [2 * np.pi * k / n for k in range(n)]


# --- layouts (plane coordinates, metres) ---------------------------------------------------------
def corridor(length: float = 30.0, half_width: float = 1.0, t: float = 0.2):
    """Along +X2 from x = -1 (closed) to ``length`` (closed far beyond the sensor range)."""
    return box_walls(-1.0, -half_width, length, half_width, t)


def t_junction(t: float = 0.2):
    """A stem x in [-3, 0], |y| <= 1, meeting a crossbar x in [0, 2.5], |y| <= 6."""
    return [
        (-3.0 - t, -1.0 - t, -3.0, 1.0 + t),  # stem end
        (-3.0, 1.0, 0.0, 1.0 + t), (-3.0, -1.0 - t, 0.0, -1.0),  # stem sides
        (-t, 1.0, 0.0, 6.0 + t), (-t, -6.0 - t, 0.0, -1.0),  # crossbar near side, beside the stem
        (2.5, -6.0 - t, 2.5 + t, 6.0 + t),  # crossbar far wall
        (-t, 6.0, 2.5, 6.0 + t), (-t, -6.0 - t, 2.5, -6.0),  # crossbar ends
    ]


def two_rooms_with_door(door_y=(1.0, 2.0), t: float = 0.2):
    """Rooms x in [0, 4] and [4.2, 8], y in [0, 4], joined by a door gap in the wall x in [4, 4.2]."""
    return box_walls(0.0, 0.0, 8.0, 4.0, t) + [(4.0, 0.0, 4.0 + t, door_y[0]), (4.0, door_y[1], 4.0 + t, 4.0)]
