"""Depth back-projection and the input checks of depth images and camera poses.

Pixel ``(u, v)`` has its centre at ``(u + 0.5, v + 0.5)`` in the intrinsics' coordinates, so with
``cx = W / 2`` the principal ray passes through the image centre (Habitat's pinhole model). What a
frame gives the obstacle map is :mod:`evaltool.geometry.depth_points` (its obstacle and floor points)
and :mod:`evaltool.geometry.free_space` (the free-space polygon its rays carve).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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
def pixel_uv(intrinsics: CameraIntrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The x and y columns of :func:`_rays` as contiguous arrays, of every ``stride``-th pixel along
    both axes (row-major, as ``depth[::stride, ::stride].ravel()``; cached per intrinsics)."""
    rays = _rays(intrinsics)
    grid = rays.reshape(intrinsics.height, intrinsics.width, 3)[::stride, ::stride]
    u, v = np.ascontiguousarray(grid[..., 0]).ravel(), np.ascontiguousarray(grid[..., 1]).ravel()
    u.setflags(write=False)
    v.setflags(write=False)
    return u, v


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
