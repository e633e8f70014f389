"""The frame of a 2-D grid over the BEV plane (X2 = -z, Y2 = -x; see :mod:`evaltool.data.pose`).

Cell ``(row, col)`` covers plane points with ``col = floor((X2 - origin[0]) / resolution)`` and
``row = floor((Y2 - origin[1]) / resolution)``: columns grow along +X2, rows along +Y2. Display code
flips or rotates as it needs; the grid itself never does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridFrame:
    """Where a grid lies on the plane.

    Attributes:
        origin: plane coordinates (m) of the corner of cell (0, 0).
        resolution: cell side (m).
        shape: (rows, cols).
    """

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]

    def to_cell(self, points_2d) -> np.ndarray:
        """(..., 2) plane points -> (..., 2) integer ``(row, col)`` (may lie outside the grid)."""
        q = np.asarray(points_2d, dtype=float)
        if q.ndim == 1:  # one point (the common case per action): the same floors, without np.stack
            x, y = q.tolist()
            try:
                return np.array([math.floor((y - self.origin[1]) / self.resolution),
                                 math.floor((x - self.origin[0]) / self.resolution)], dtype=np.int64)
            except (ValueError, OverflowError):  # not finite, or beyond int64: numpy's cast, as below
                pass
        col = np.floor((q[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((q[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def to_flat(self, points_2d) -> np.ndarray:
        """(N, 2) plane points -> (N,) flat indices ``row * cols + col`` of their :meth:`to_cell` cells
        (the same floors, per coordinate column): for points the grid holds, to index it raveled.

        The index is summed in float64, exact for any grid below 2**53 cells, and cast once.
        """
        q = np.asarray(points_2d, dtype=float)
        col = q[:, 0] - self.origin[0]
        col /= self.resolution
        np.floor(col, out=col)
        flat = q[:, 1] - self.origin[1]
        flat /= self.resolution
        np.floor(flat, out=flat)
        flat *= self.shape[1]
        flat += col
        return flat.astype(np.int64)

    def to_plane(self, cells) -> np.ndarray:
        """(..., 2) ``(row, col)`` -> (..., 2) plane coordinates of the cell centres."""
        c = np.asarray(cells, dtype=float)
        x = self.origin[0] + (c[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (c[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, cells) -> np.ndarray:
        c = np.asarray(cells)
        return (c[..., 0] >= 0) & (c[..., 0] < self.shape[0]) & (c[..., 1] >= 0) & (c[..., 1] < self.shape[1])

    @classmethod
    def covering(cls, lo, hi, resolution: float, margin: float = 0.0) -> GridFrame:
        """The grid covering the plane box ``lo``..``hi`` (each (2,), metres) plus ``margin``."""
        lo = np.asarray(lo, dtype=float) - margin
        hi = np.asarray(hi, dtype=float) + margin
        cols = int(np.ceil((hi[0] - lo[0]) / resolution)) + 1
        rows = int(np.ceil((hi[1] - lo[1]) / resolution)) + 1
        return cls(origin=(float(lo[0]), float(lo[1])), resolution=float(resolution), shape=(rows, cols))
