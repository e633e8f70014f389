"""Sparse frames: what of each frame between decisions its reader takes, so the simulator casts no more.

A :class:`SparseFrames` is the reader's promise (``Policy.frame_stride`` / ``Policy.frame_ceiling``;
SparseNav's obstacle map at depth stride k ignoring points at or above ``z_max``): the simulator then
casts only every k-th depth pixel's ray along both axes, and leaves out the top pixel rows whose every
ray can only give a point the reader ignores. Every pixel cast equals the whole frame's, depth noise
included, so a reader of only those pixels acts exactly as with whole frames; the run config turns
them off with ``speed.sparse_frames: false`` (:mod:`evaltool.runs.speed`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.errors import SimulationError


@dataclass(frozen=True)
class SparseFrames:
    """Attributes:
    stride: k > 1 casts only every k-th depth pixel's ray along both axes (depth 0, i.e. invalid,
        elsewhere; no instance ids, no RGB); 1: every pixel.
    ceiling: ``(height, min_depth)``: the reader ignores every depth point at or above ``height`` (m)
        over its floor and every depth below ``min_depth`` (m), as an obstacle map with
        ``z_max = height`` does; ``None``: it reads every row.
    """

    stride: int = 1
    ceiling: tuple[float, float] | None = None

    def __post_init__(self):
        k = self.stride
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise SimulationError(f"frame_stride = {k!r}: expected an integer >= 1 (pixels)")
        object.__setattr__(self, "stride", int(k))
        if self.ceiling is not None:
            try:
                height, min_depth = (float(v) for v in self.ceiling)
            except (TypeError, ValueError):
                height = min_depth = float("nan")
            if not (np.isfinite(height) and np.isfinite(min_depth) and min_depth >= 0):
                raise SimulationError(f"frame_ceiling = {self.ceiling!r}: expected (height m, min_depth m >= 0)")
            object.__setattr__(self, "ceiling", (height, min_depth))

    @property
    def sparse(self) -> bool:
        """Whether frames are cast sparsely at all (a stride or a ceiling)."""
        return self.stride > 1 or self.ceiling is not None

    def first_row(self, intrinsics: CameraIntrinsics, T: np.ndarray, floor: float) -> int:
        """The first strided pixel row to cast from a camera at ``T`` over a floor at height ``floor``
        (m): the rows above it are those whose every ray can only give a point the reader ignores (a
        1 um margin over floating-point rounding; for a level camera at the agent's height, the upper
        half of the image); 0 without a ceiling."""
        if self.ceiling is None:
            return 0
        height, min_depth = self.ceiling
        k = self.stride
        y = (np.arange(0, intrinsics.height, k) + 0.5 - intrinsics.cy) / intrinsics.fy
        x = (np.arange(0, intrinsics.width, k) + 0.5 - intrinsics.cx) / intrinsics.fx
        R = np.asarray(T, dtype=float)[:3, :3]
        # the smallest world-up component of each row's rays (camera z = 1: a point at planar depth z
        # lies z * up above the camera), and the camera's height over the agent's floor
        up = R[1, 1] * y + R[1, 2] + float(np.min(R[1, 0] * x))
        over_floor = float(T[1, 3]) - float(floor)
        ignored = (up >= 0) & (over_floor + min_depth * up >= height + 1e-6)
        if ignored.all():
            return len(y) - 1
        return int(np.argmin(ignored))  # the rows before the first needed one
