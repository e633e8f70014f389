"""Rendering by ray casting (open3d ``RaycastingScene``): planar depth, instance ids, shaded RGB.

All triangles of the scene are added once; the hit primitive id indexes ``Scene.face_object_ids``,
which gives the instance image. RGB is the instance colour (structure: :data:`STRUCTURE_COLOR`) with
Lambert shading under a head light (the light sits at the camera, so shading is ``|cos|`` of the
angle between the ray and the hit normal), or, where the mesh carries vertex colours, those colours
interpolated with the hit's barycentric coordinates and left unshaded. Depth noise is applied by the
caller (:class:`DepthNoise`) so that the renderer itself stays deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.errors import ConfigError
from evaltool.frame_cache import FrameCache, FrameKey
from evaltool.scenes.scene import NO_OBJECT, Scene
from evaltool.sim.footprint import ObjectBoxes, pixel_window
from evaltool.sim.raycast import RayCaster

#: RGB of faces that belong to no object (walls, floor, unlabelled meshes)
STRUCTURE_COLOR = (200, 200, 200)
#: share of the light that reaches a surface regardless of its orientation
AMBIENT = 0.35


@dataclass(frozen=True)
class DepthNoise:
    """Seeded depth noise: Gaussian with ``sigma = sigma_base + sigma_quadratic * z**2`` and dropout.

    Attributes:
        sigma_base: constant part of the standard deviation (m).
        sigma_quadratic: depth-squared part (1/m): a RealSense-like sensor is about 0.002-0.005.
        dropout: fraction of valid pixels set to 0 (invalid), uniformly at random.
        seed: seed of the generator the simulator makes from this config.
    """

    sigma_base: float = 0.0
    sigma_quadratic: float = 0.0025
    dropout: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.sigma_base < 0 or self.sigma_quadratic < 0 or not 0.0 <= self.dropout <= 1.0:
            raise ConfigError(f"invalid depth noise {self}: sigmas must be >= 0 and dropout in [0, 1]")

    def generator(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A noisy copy of ``depth`` (float32); invalid pixels (0) stay 0, negative results become 0."""
        valid = depth > 0
        sigma = self.sigma_base + self.sigma_quadratic * np.square(depth, dtype=np.float32)
        noisy = depth + rng.standard_normal(depth.shape, dtype=np.float32) * sigma
        if self.dropout > 0:
            valid &= rng.random(depth.shape, dtype=np.float32) >= self.dropout
        return np.where(valid, np.maximum(noisy, 0.0), 0.0).astype(np.float32)


@dataclass
class _Rows:
    """Which value (its bytes; ``None``: none yet) a part of a ray buffer's rows holds, from which row down."""

    value: bytes | None
    start: int

    def stale(self, value: bytes, r0: int) -> bool:
        """Whether rows ``r0``.. must be rewritten to hold ``value``; if so, they are taken as rewritten."""
        if r0 >= self.start and value == self.value:
            return False
        self.value, self.start = value, r0
        return True


@dataclass
class _RayBuffer:
    """The reused rays of one (intrinsics, stride): camera-frame directions (H, W, 3), the open3d rays
    (H, W, 6) and their tensor (shared memory), and which origin (float32 bytes) the origin columns
    and which rotation the direction columns hold, each from some row down."""

    directions: np.ndarray
    rays: np.ndarray
    tensor: object
    origin: _Rows = field(init=False)
    rotation: _Rows = field(init=False)

    def __post_init__(self):
        self.origin, self.rotation = _Rows(None, len(self.rays)), _Rows(None, len(self.rays))


class Renderer:
    """Renders a :class:`~evaltool.scenes.scene.Scene` from OpenCV-convention camera poses.

    ``cache``: where depth-only frames are kept and found again (:mod:`evaltool.frame_cache`; ``None``:
    every frame is cast); ``threads``: the ray caster's threads per cast (0: every core).
    """

    def __init__(self, scene: Scene, *, cache: FrameCache | None = None, threads: int = 0):
        self.scene = scene
        self.caster = RayCaster(scene, threads)
        ids = np.asarray(scene.face_object_ids, dtype=np.int32)
        # one extra slot at the end: the primitive id of a miss (INVALID_ID) is clamped onto it
        self._face_ids = np.append(ids, np.int32(NO_OBJECT))
        palette = {oid: np.asarray(obj.color, dtype=np.uint8) for oid, obj in scene.objects.items()}
        colors = np.tile(np.asarray(STRUCTURE_COLOR, dtype=np.float32), (len(ids) + 1, 1))
        for oid, color in palette.items():  # one assignment per object, not per face
            colors[np.append(ids == oid, False)] = color
        self._face_colors = colors
        self._ray_buffers: dict = {}
        self.cache = cache
        self._owner = None if cache is None else cache.new_owner()
        self._boxes = None
        self._vertex_colors = None
        if scene.vertex_colors is not None:
            self._vertex_colors = np.asarray(scene.vertex_colors, dtype=np.float32)[:, :3]
            self._faces = np.asarray(scene.faces, dtype=np.int64)

    def rays(self, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray, stride: int = 1, row_start: int = 0):
        """The open3d rays (H, W, 6) of one frame, in a buffer reused per intrinsics: valid until the
        next :meth:`render` with the same intrinsics (copy to keep them).

        Same rays as open3d's ``create_rays_pinhole(K, extrinsic, w, h)`` (direction camera-z = 1,
        so ``t_hit`` is planar depth): the camera-frame directions are made once per intrinsics and
        rotated per pose into a buffer allocated once, which spares the allocation of a fresh
        (H, W, 6) tensor per frame (about a quarter of a 640x480 ``cast_rays`` here). ``stride`` > 1:
        only the rays of every ``stride``-th pixel along both axes (``[::stride, ::stride]`` of the
        full image's), so each ray is bit for bit the full image's ray of that pixel. ``row_start``:
        only the (strided) rows from this one down, the same rays again.
        """
        key = (intrinsics, int(stride))
        cached = self._ray_buffers.get(key)
        if cached is None:
            u, v = np.meshgrid(np.arange(intrinsics.width) + 0.5, np.arange(intrinsics.height) + 0.5)
            x, y = (u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy
            d_cam = np.stack([x, y, np.ones_like(u)], axis=-1).astype(np.float32)[::stride, ::stride]
            d_cam = np.ascontiguousarray(d_cam)
            buf = np.empty((*d_cam.shape[:2], 6), dtype=np.float32)
            cached = _RayBuffer(d_cam, buf, self.caster.tensor(buf))
            self._ray_buffers[key] = cached
        d_cam, buf, tensor = cached.directions, cached.rays, cached.tensor
        r0 = int(row_start)
        if not 0 <= r0 < len(buf):
            raise ValueError(f"row_start = {row_start!r}: expected 0 <= row_start < {len(buf)}")
        T = np.asarray(T_world_camera, dtype=np.float64)
        origin = T[:3, 3].astype(np.float32)
        # the origin columns are rewritten only when the camera moved (not after a turn) or rows
        # above those written are needed: a strided write of 3 of every 6 floats costs a third of this
        if cached.origin.stale(origin.tobytes(), r0):
            buf[r0:, :, :3] = origin
        # the direction columns likewise only when the camera turned (not after a step forward)
        R = T[:3, :3].T.astype(np.float32)
        rewrite = cached.rotation.stale(R.tobytes(), r0)
        if r0:
            d_cam, buf = d_cam[r0:], buf[r0:]
            tensor = self.caster.tensor(buf)  # a view of the rows (contiguous): no copy
        if rewrite:
            # into the strided half of the buffer: numpy's own loop, not BLAS, so each ray's value
            # does not depend on the image size (tests/sim/test_render.py checks strided == full[::k, ::k])
            np.matmul(d_cam, R, out=buf[..., 3:])
        return tensor

    def render(
        self,
        intrinsics: CameraIntrinsics,
        T_world_camera: np.ndarray,
        min_depth: float = 0.0,
        max_depth: float = 10.0,
        *,
        with_rgb: bool = True,
        stride: int = 1,
        row_start: int = 0,
        with_ids: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """One frame: ``(depth, instance_ids, rgb)``.

        ``depth`` (H, W) float32 is planar z-depth (m), 0 outside ``[min_depth, max_depth]`` and on
        misses; ``instance_ids`` (H, W) int32 is the object each pixel's ray hits (-1: structure or
        nothing), whatever the depth range; ``rgb`` (H, W, 3) uint8, or ``None`` without ``with_rgb``.
        ``stride`` > 1 casts only every ``stride``-th pixel's ray along both axes: the images are
        ``[::stride, ::stride]`` of the full frame's, value for value; ``row_start`` > 0 casts only
        the strided rows from that one down: ``[row_start * stride::stride, ::stride]``. Without
        ``with_ids`` the instance ids are ``None`` (a sparse frame's depth is all its reader uses).

        Depth alone (neither ids nor RGB) comes from the renderer's frame cache
        (:mod:`evaltool.frame_cache`) when this renderer cast the same frame before: the same
        values, in a read-only array.
        """
        if not (with_ids or with_rgb) and self.cache is not None:
            T = np.asarray(T_world_camera, dtype=np.float64)

            def cast() -> np.ndarray:
                return self._depth(self.caster.cast(self.rays(intrinsics, T, stride, row_start)), min_depth, max_depth)

            key = self.frame_key(intrinsics, T, stride, row_start, min_depth, max_depth)
            return self.cache.get(key, cast), None, None
        rays = self.rays(intrinsics, T_world_camera, stride, row_start)
        ans = self.caster.cast(rays)
        depth = self._depth(ans, min_depth, max_depth)
        face = self._faces_hit(ans)
        ids = self._face_ids[face] if with_ids else None
        rgb = self._shade(ans, rays, face) if with_rgb else None
        return depth, ids, rgb

    def frame_key(self, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray, stride: int = 1, row_start: int = 0,
                  min_depth: float = 0.0, max_depth: float = 10.0) -> tuple:
        """What a depth-only :meth:`render` with these arguments is a function of: this renderer (its
        mesh), the camera, stride, first row, depth range and the pose's float64 bits. Two renders
        with the same key give the same depth, bit for bit (:mod:`evaltool.frame_cache`)."""
        T = np.asarray(T_world_camera, dtype=np.float64)
        return (self._owner, intrinsics, int(stride), int(row_start), float(min_depth), float(max_depth), T.tobytes())

    def cached_key(self, *args, **kwargs) -> FrameKey | None:
        """:meth:`frame_key` (same arguments) with this renderer's cache, for the frame's readers to keep
        what they make of it there; ``None`` without a cache."""
        return None if self.cache is None else FrameKey(self.frame_key(*args, **kwargs), self.cache)

    @staticmethod
    def _depth(ans: dict, min_depth: float, max_depth: float) -> np.ndarray:
        """Planar depth of a cast, 0 outside ``[min_depth, max_depth]`` and on misses."""
        t_hit = ans["t_hit"].numpy()
        return np.where((t_hit >= min_depth) & (t_hit <= max_depth), t_hit, np.float32(0.0))

    def _faces_hit(self, ans: dict) -> np.ndarray:
        """Each ray's face index, a miss clamped onto the extra slot of ``_face_ids`` (NO_OBJECT)."""
        return np.minimum(ans["primitive_ids"].numpy(), len(self._face_ids) - 1)

    @property
    def object_boxes(self):
        """The scene's per-object boxes (:class:`~evaltool.sim.footprint.ObjectBoxes`), made on first use."""
        if self._boxes is None:
            self._boxes = ObjectBoxes.of(self.scene)
        return self._boxes

    def window(self, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray, object_ids, pad: int = 0) -> np.ndarray:
        """(H, W) bool: the pixels that may show one of ``object_ids``, and ``pad`` more around them
        (:func:`~evaltool.sim.footprint.pixel_window`)."""
        lo, hi = self.object_boxes.select(object_ids)
        return pixel_window(lo, hi, intrinsics, T_world_camera, pad)

    def render_pixels(self, intrinsics: CameraIntrinsics, T_world_camera: np.ndarray, pixels: np.ndarray,
                      min_depth: float = 0.0, max_depth: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        """Depth and instance ids (each (N,)) of some pixels of the whole frame: ``pixels`` are flat
        indices into the (H, W) image. The rays are the whole frame's own (the same buffer), so each
        value equals :meth:`render`'s at that pixel."""
        self.rays(intrinsics, T_world_camera)
        buf = self._ray_buffers[(intrinsics, 1)].rays
        rays = buf.reshape(-1, 6)[np.asarray(pixels, dtype=np.intp)]  # a fresh C-contiguous copy
        ans = self.caster.cast(self.caster.tensor(rays))
        return self._depth(ans, min_depth, max_depth), self._face_ids[self._faces_hit(ans)]

    def _shade(self, ans: dict, rays, face: np.ndarray) -> np.ndarray:
        hit = face < len(self._face_ids) - 1
        if self._vertex_colors is not None:
            uv = ans["primitive_uvs"].numpy()
            corners = self._vertex_colors[self._faces[np.where(hit, face, 0)]]  # (H, W, 3 corners, 3)
            w = np.stack([1.0 - uv[..., 0] - uv[..., 1], uv[..., 0], uv[..., 1]], axis=-1)
            color = np.einsum("hwk,hwkc->hwc", w, corners)
        else:
            normals = ans["primitive_normals"].numpy()
            d = rays.numpy()[..., 3:]
            cos = np.abs(np.einsum("hwc,hwc->hw", normals, d)) / np.linalg.norm(d, axis=-1)
            color = self._face_colors[face] * (AMBIENT + (1.0 - AMBIENT) * cos)[..., None]
        color = np.where(hit[..., None], color, 0.0)
        return np.clip(np.rint(color), 0, 255).astype(np.uint8)
