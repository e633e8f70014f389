"""Segmenters (``SEGMENTERS``): one interface, image + labels -> instance segments (mask, label, score).

Every mask a segmenter returns has the depth image's pixels (:func:`resample_mask` maps a mask from
the RGB camera's pixels through the two intrinsics), so the landmark memory back-projects it with
the depth frame's K and pose. A segment may carry a point ``position`` instead of a mask (the
``vlm-coarse`` localization). A segmenter gets the frame as an
:class:`~evaltool.data.observation.Observation`, which has no instance image; one whose ``privileged``
is true reads the simulator's instance image through the :class:`~evaltool.agent.truth.GroundTruth`
handle, given to it in :meth:`Segmenter.reset` (``truth.frame()``: the current frame's).
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from evaltool.errors import PerceptionError
from evaltool.registry import Registry


@dataclass(frozen=True)
class Segment:
    """One instance: its label (the query label it answers), score (0-1), mask (H, W) bool at depth
    resolution, or a world point ``position`` (3,) where the segmenter localizes without a mask."""

    label: str
    score: float
    mask: np.ndarray | None = None
    position: np.ndarray | None = None

    @property
    def pixels(self) -> int:
        return int(np.count_nonzero(self.mask)) if self.mask is not None else 0


class Segmenter(ABC):
    """Subclasses set ``name``, ``Config``, ``stand_ins`` and implement :meth:`segment`."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = object
    privileged: bool = False
    stand_ins: tuple[str, ...] = ()
    #: ``mask``, ``box`` or ``coarse``: how its segments localize (the grounding-table row)
    localization: ClassVar[str] = "mask"

    def __init__(self, config: Any = None):
        self.config = config if config is not None else self.Config()
        self.truth = None
        self.rng = np.random.default_rng(0)

    def reset(self, episode_id: str, truth=None) -> None:
        """A new episode: the noise generator is reseeded from (config seed, episode id); ``truth`` is
        the ground-truth handle, given only to a privileged segmenter."""
        self.truth = truth if self.privileged else None
        seed = int(getattr(self.config, "seed", 0))
        self.rng = np.random.default_rng([seed, zlib.crc32(str(episode_id).encode())])

    @abstractmethod
    def segment(self, obs, labels: tuple[str, ...]) -> list[Segment]:
        """The instances of ``labels`` in ``obs`` (masks at depth resolution)."""

    def input_image(self, obs) -> np.ndarray:
        """The image a call reads (its pixels are the call's cost): the depth frame here (the
        instance image a privileged segmenter reads has the depth image's pixels)."""
        return obs.depth


#: segmenters by name (classes)
SEGMENTERS: Registry[type[Segmenter]] = Registry("segmenter", base=Segmenter)


def resample_mask(mask, src, dst) -> np.ndarray:
    """A mask of the camera with intrinsics ``src`` as seen by the registered camera ``dst`` (same
    centre and orientation): each ``dst`` pixel centre looks up the ``src`` pixel its ray hits
    (nearest), pixels outside ``src`` are False. Vectorized; a mask of the wrong size is an error."""
    m = np.asarray(mask)
    if m.shape != (src.height, src.width):
        raise PerceptionError(f"mask is {m.shape[1] if m.ndim > 1 else '?'}x{m.shape[0]} (WxH) but its camera is "
                              f"{src.width}x{src.height}")
    if src == dst:
        return m.astype(bool, copy=False)
    u = ((np.arange(dst.width) + 0.5 - dst.cx) / dst.fx) * src.fx + src.cx
    v = ((np.arange(dst.height) + 0.5 - dst.cy) / dst.fy) * src.fy + src.cy
    ui, vi = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
    ok_u = (ui >= 0) & (ui < src.width)
    ok_v = (vi >= 0) & (vi < src.height)
    out = m.astype(bool)[np.clip(vi, 0, src.height - 1)[:, None], np.clip(ui, 0, src.width - 1)[None, :]]
    return out & ok_v[:, None] & ok_u[None, :]


def make_segmenter(name: str, config: Any = None, *, where: str = "policy_config.segmenter_config") -> Segmenter:
    """A segmenter by name; ``config`` is its ``Config`` or a mapping validated against it."""
    return SEGMENTERS.spec(name, config, where=where).build()


from evaltool.perception.segmenters import box, oracle, sam3, vlm_coarse  # noqa: E402, F401  (register them)
