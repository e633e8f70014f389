"""A cache of what one sparse depth frame gives: the same pose of a scene is cast, and its points
classified, once.

The rows of an ablation table run the same episodes from the same start, and until their decisions
part they take the same actions, so they pass through the same poses: on the embedded suite 47 % of
gen-r2r's and 39 % of gen-rxr's poses repeat another row's pose of the same episode exactly
(docs/performance.md). Two kinds of entry:

- a sparse frame (:meth:`~evaltool.sim.render.Renderer.render` without ids and RGB), a function of
  the scene, the camera, the stride, the first row, the depth range and the camera pose alone: its
  rays are made from the pose's float bits and open3d casts each ray on its own, so the frame cast
  before at the same key (:meth:`~evaltool.sim.render.Renderer.frame_key`) is the frame casting again
  would give, bit for bit. Depth noise is drawn by the simulator after the cast, from the episode's
  own generator, so it is not part of what is cached;
- what the obstacle map takes from such a frame before it touches the grid (its obstacle points, its
  free-space polygon and its counts: :meth:`~evaltool.geometry.obstacle_map.ObstacleMap.integrate`),
  a function of the frame, the floor height and the map's settings. The simulator marks a noiseless
  sparse frame's observation with a :class:`FrameKey` (``extras["frame_key"]``: the key and the cache
  its renderer keeps frames in); a frame without one (noise, a log, a whole frame) is computed as always.

Both are held read-only, and both are what computing them again gives, so no result depends on the
cache. A :class:`FrameCache` is one least-recently-used store bounded in bytes; whoever runs episodes
makes one and hands it to the renderers (``speed.frame_cache_mb``, :mod:`evaltool.runs.speed`): a run
one for its episodes, an ablation worker one for every unit it runs (the ablation runner keeps an
episode's rows together in a unit so that one worker sees them, :func:`evaltool.ablate.work.make_units`).
"""

from __future__ import annotations

import itertools
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: the kind of entry a rendered depth frame is counted under (``FrameCache.get``'s default)
FRAME = "frame"


class FrameCache:
    """A least-recently-used store of read-only values, at most ``max_bytes`` of them in all: arrays
    (made read-only as they are stored) or objects with an ``nbytes`` of their own that keep
    themselves read-only."""

    def __init__(self, max_bytes: int):
        self.max_bytes = int(max_bytes)
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self.bytes = 0
        #: per kind of entry (``get``'s ``kind``): [misses, hits]
        self.counts: dict[str, list[int]] = {}
        self._owners = itertools.count()

    def new_owner(self) -> int:
        """A key part for one renderer's frames (its scene and mesh), never given twice by this cache."""
        return next(self._owners)

    def __len__(self) -> int:
        return len(self._items)

    @property
    def misses(self) -> int:
        return sum(c[0] for c in self.counts.values())

    @property
    def hits(self) -> int:
        return sum(c[1] for c in self.counts.values())

    def kind_counts(self, kind: str = FRAME) -> tuple[int, int]:
        """``(misses, hits)`` of one kind of entry so far (``(0, 0)`` before its first ``get``)."""
        misses, hits = self.counts.get(kind, (0, 0))
        return misses, hits

    def get(self, key: Hashable, make: Callable[[], Any], kind: str = FRAME) -> Any:
        """The value stored at ``key``, else ``make()``'s, stored (read-only) when it fits; counted as a
        hit or a miss of ``kind``."""
        count = self.counts.setdefault(kind, [0, 0])
        found = self._items.get(key) if self.max_bytes > 0 else None
        if found is not None:
            self._items.move_to_end(key)
            count[1] += 1
            return found
        count[0] += 1
        value = make()
        if self.max_bytes <= 0 or value.nbytes > self.max_bytes:
            return value
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        self._items[key] = value
        self.bytes += value.nbytes
        while self.bytes > self.max_bytes:
            _, old = self._items.popitem(last=False)
            self.bytes -= old.nbytes
        return value

    def clear(self) -> None:
        self._items.clear()
        self.bytes = 0


@dataclass(frozen=True)
class FrameKey:
    """What a noiseless sparse frame is a function of (:meth:`~evaltool.sim.render.Renderer.frame_key`),
    and the cache its renderer keeps frames in, where what is made from the frame may be kept too."""

    key: tuple
    cache: FrameCache = field(compare=False, repr=False)
