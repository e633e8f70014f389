"""What one depth frame gives the obstacle map before the map's own state enters (:class:`FrameProduct`),
made by :func:`frame_product`, or taken from the frame's cache when its key says the same frame was
taken before with the same settings (:mod:`evaltool.frame_cache`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.geometry.config import MapConfig
from evaltool.geometry.depth_points import classify_depth
from evaltool.geometry.free_space import frame_free_space
from evaltool.geometry.projection import DepthCounts, camera_plane_forward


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


def frame_product(depth: np.ndarray, intrinsics: CameraIntrinsics, T: np.ndarray, cam: np.ndarray, floor_height: float,
                  cfg: MapConfig, frame_key=None) -> FrameProduct:
    """The product of a checked depth frame taken by a camera at ``T`` (plane position ``cam``) over a
    floor at ``floor_height``; with a :class:`~evaltool.frame_cache.FrameKey`, kept in (and taken from)
    its cache under the key, the floor height and every map setting the product depends on."""

    def make() -> FrameProduct:
        fp = classify_depth(depth, intrinsics, T, cfg.min_depth, cfg.max_depth, floor_height, cfg.z_min, cfg.z_max,
                            cfg.stride_for(intrinsics))
        poly = frame_free_space(cam, camera_plane_forward(T), fp, np.deg2rad(cfg.ray_angle_step_deg))
        return FrameProduct(fp.obstacles, poly, fp.counts, fp.obstacle_count, fp.floor_count, fp.overhead,
                            fp.below_floor)

    if frame_key is None:
        return make()
    key = ("map frame", frame_key.key, float(floor_height), float(cfg.min_depth), float(cfg.max_depth),
           float(cfg.z_min), float(cfg.z_max), cfg.stride_for(intrinsics), float(cfg.ray_angle_step_deg),
           float(cfg.rotation_tolerance))
    return frame_key.cache.get(key, make, kind="map frame")
