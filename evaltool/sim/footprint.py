"""Where scene objects can show in a pinhole image: per-object boxes and the pixel windows they cover.

A pixel's instance id is the object its ray hits first, so a pixel whose ray cannot meet an object's
axis-aligned box can never show that object. :func:`pixel_window` gives, for a camera pose, every
pixel whose ray may meet one of some boxes: the box clipped to the half-space in front of the
camera (``z >= NEAR``, camera frame) is a convex polytope, its image is the convex hull of its
vertices' images, so the bounding rectangle of those (plus :data:`MARGIN` pixels each side for the
float32 rays) holds every such pixel. Rendering only that window gives the same ids and depths there
as the whole frame (:meth:`evaltool.sim.render.Renderer.render_pixels`), which is all a reader of
those objects' pixels needs (the visibility stand-in at a decision).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.scenes.scene import NO_OBJECT, Scene

#: the clipping plane in front of the camera (m, camera z): a hit nearer than this is not considered
NEAR = 1e-6
#: pixels added on each side of a window, for the rounding of float32 rays
MARGIN = 2
#: the 12 edges of a box, as pairs of corner indices (corner k has bit 0: x, bit 1: y, bit 2: z high)
_EDGES = np.array([(a, a | b) for b in (1, 2, 4) for a in range(8) if not a & b])
#: (8, 3) which corners take the box's high coordinate on each axis
_HIGH = np.array([[(k >> axis) & 1 for axis in range(3)] for k in range(8)], dtype=bool)


@dataclass(frozen=True)
class ObjectBoxes:
    """Axis-aligned boxes of a scene's objects, over the float32 vertices the ray caster holds.

    Attributes:
        ids: (M,) int64 object ids with at least one face, ascending.
        lo, hi: (M, 3) float64 box corners (m, Habitat frame).
    """

    ids: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def of(cls, scene: Scene) -> ObjectBoxes:
        oid = np.asarray(scene.face_object_ids, dtype=np.int64)
        keep = np.flatnonzero(oid != NO_OBJECT)
        order = keep[np.argsort(oid[keep], kind="stable")]
        verts = np.asarray(scene.vertices, dtype=np.float32).astype(np.float64)
        tri = verts[np.asarray(scene.faces, dtype=np.int64)[order]]  # (n, 3 corners, 3)
        ids, first = np.unique(oid[order], return_index=True)
        if not len(ids):
            empty = np.zeros((0, 3))
            return cls(ids, empty, empty)
        lo = np.minimum.reduceat(tri.min(axis=1), first, axis=0)
        hi = np.maximum.reduceat(tri.max(axis=1), first, axis=0)
        return cls(ids, lo, hi)

    def select(self, object_ids) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the given ids that have faces (ids without any are left out: they never show)."""
        want = np.asarray(sorted({int(i) for i in object_ids}), dtype=np.int64)
        idx = np.searchsorted(self.ids, want)
        idx = idx[idx < len(self.ids)]
        idx = idx[np.isin(self.ids[idx], want)]
        return self.lo[idx], self.hi[idx]


def pixel_window(lo: np.ndarray, hi: np.ndarray, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray,
                 pad: int = 0) -> np.ndarray:
    """(H, W) bool: the pixels whose rays may meet one of the boxes ``lo``/``hi`` (M, 3), seen from an
    OpenCV-convention camera (``T_world_camera`` camera-to-world, rays ``((u + 0.5 - cx) / fx,
    (v + 0.5 - cy) / fy, 1)``), and ``pad`` more pixels around them (a reader that dilates a mask by
    that much). Conservative: it may hold pixels that show none of them, never misses one that does
    (hits nearer than :data:`NEAR` to the camera plane aside)."""
    if pad < 0:
        raise ValueError(f"pad = {pad!r}: expected pixels >= 0")
    m = MARGIN + int(pad)
    H, W = int(intrinsics.height), int(intrinsics.width)
    mask = np.zeros((H, W), dtype=bool)
    if not len(lo):
        return mask
    world = np.where(_HIGH[None], hi[:, None, :], lo[:, None, :])  # (M, 8, 3)
    T = np.asarray(T_world_camera, dtype=np.float64)
    cam = (world - T[:3, 3]) @ T[:3, :3]  # R^T (p - o), row form
    z = cam[..., 2]
    a, b = cam[:, _EDGES[:, 0]], cam[:, _EDGES[:, 1]]  # (M, 12, 3)
    za, zb = a[..., 2], b[..., 2]
    cross = (za - NEAR) * (zb - NEAR) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, (NEAR - za) / (zb - za), np.nan)
    cut = a + t[..., None] * (b - a)  # NaN where the edge does not cross the plane
    pts = np.concatenate([np.where((z >= NEAR)[..., None], cam, np.nan), cut], axis=1)  # (M, 20, 3)
    seen = ~np.all(np.isnan(pts[..., 2]), axis=1)
    if not seen.any():
        return mask
    pts = pts[seen]
    with np.errstate(invalid="ignore"):
        X, Y = pts[..., 0] / pts[..., 2], pts[..., 1] / pts[..., 2]
    # pixel u's ray has X = (u + 0.5 - cx) / fx: u in [X_min fx + cx - 0.5, X_max fx + cx - 0.5]
    u0 = np.ceil(np.nanmin(X, axis=1) * intrinsics.fx + intrinsics.cx - 0.5) - m
    u1 = np.floor(np.nanmax(X, axis=1) * intrinsics.fx + intrinsics.cx - 0.5) + m
    v0 = np.ceil(np.nanmin(Y, axis=1) * intrinsics.fy + intrinsics.cy - 0.5) - m
    v1 = np.floor(np.nanmax(Y, axis=1) * intrinsics.fy + intrinsics.cy - 0.5) + m
    u0, v0 = np.clip(u0, 0, W), np.clip(v0, 0, H)
    u1, v1 = np.clip(u1 + 1, 0, W), np.clip(v1 + 1, 0, H)  # exclusive ends
    for r0, r1, c0, c1 in zip(v0.astype(int), v1.astype(int), u0.astype(int), u1.astype(int), strict=True):
        mask[r0:r1, c0:c1] = True  # one slice per box in view (a few per decision)
    return mask
