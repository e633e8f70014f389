"""Cell windows of a grid and what the obstacle map keeps per window: :class:`Box` (a half-open
window), the connected components of the navigable cells inside one (:class:`NavComponents`), and
marking cells by flat index (:func:`mark_flat`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class Box(NamedTuple):
    """A half-open cell window ``[r0, r1) x [c0, c1)``; empty when ``r0 >= r1`` or ``c0 >= c1``."""

    r0: int
    r1: int
    c0: int
    c1: int

    @classmethod
    def empty(cls) -> Box:
        return cls(0, 0, 0, 0)

    @classmethod
    def around_pixels(cls, pts: np.ndarray, scale: int, shape) -> Box:
        """The window (clipped to ``shape``) holding (N, 2) fixed-point ``(x, y)`` pixel coordinates
        (``scale`` units per pixel), with a margin of two cells."""
        lo = np.floor_divide(pts.min(axis=0), scale)
        hi = np.floor_divide(pts.max(axis=0), scale)
        return cls(int(lo[1]) - 2, int(hi[1]) + 3, int(lo[0]) - 2, int(hi[0]) + 3).clip(shape)

    @property
    def is_empty(self) -> bool:
        return self.r0 >= self.r1 or self.c0 >= self.c1

    @property
    def shape(self) -> tuple[int, int]:
        return self.r1 - self.r0, self.c1 - self.c0

    @property
    def slices(self) -> tuple[slice, slice]:
        return slice(self.r0, self.r1), slice(self.c0, self.c1)

    def union(self, other: Box | None) -> Box:
        if other is None or other.is_empty:
            return self
        if self.is_empty:
            return other
        return Box(min(self.r0, other.r0), max(self.r1, other.r1), min(self.c0, other.c0), max(self.c1, other.c1))

    def grow(self, k: int, shape) -> Box:
        """This window widened by ``k`` cells on every side, clipped to ``shape``."""
        if self.is_empty:
            return self
        return Box(self.r0 - k, self.r1 + k, self.c0 - k, self.c1 + k).clip(shape)

    def clip(self, shape) -> Box:
        return Box(max(self.r0, 0), min(self.r1, shape[0]), max(self.c0, 0), min(self.c1, shape[1]))


def inner(win: Box, src: Box) -> tuple[slice, slice]:
    """The slices of ``win`` inside an array covering ``src`` (``win`` lies inside ``src``)."""
    return slice(win.r0 - src.r0, win.r1 - src.r0), slice(win.c0 - src.c0, win.c1 - src.c0)


@dataclass(frozen=True)
class NavComponents:
    """The 8-connected components of a map version's navigable cells, labelled inside ``box``.

    Attributes:
        version: the map version they belong to.
        box: the window labelled (``labels`` covers it; every cell outside is impassable).
        labels: (box rows, box cols) int32 labels, 0 = impassable.
        shape: the map's shape.
    """

    version: int
    box: Box
    labels: np.ndarray
    shape: tuple[int, int]

    def label(self, cell) -> int:
        """The component of ``(row, col)``; 0 for an impassable cell or one off the grid."""
        r, c = int(cell[0]) - self.box.r0, int(cell[1]) - self.box.c0
        if 0 <= r < self.labels.shape[0] and 0 <= c < self.labels.shape[1]:
            return int(self.labels[r, c])
        return 0

    def reachable_from(self, cell) -> np.ndarray:
        """(H, W) bool mask of the component of ``cell`` (all False when it is impassable)."""
        out = np.zeros(self.shape, dtype=bool)
        lab = self.label(cell)
        if lab:
            out[self.box.slices] = self.labels == lab
        return out


def mark_flat(grid: np.ndarray, flat: np.ndarray) -> None:
    """Set the cells at C-order flat indices ``flat`` to 1: through a 1-D view of a C-contiguous grid
    (a third of ``np.put``'s time here, the same cells), else with ``np.put``."""
    if grid.flags.c_contiguous:
        grid.reshape(-1)[flat] = 1
    else:
        np.put(grid, flat, 1)
