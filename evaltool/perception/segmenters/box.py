"""``box``: the 2-D box of each mask of a base segmenter instead of the mask (the annotation-box row).

The memory then back-projects the depth inside the box, background included, as the paper's
annotation-box localization does; the outlier filter has to cope with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from evaltool.errors import ConfigError
from evaltool.perception.segmenters import SEGMENTERS, Segment, Segmenter, make_segmenter


@dataclass(frozen=True)
class WrapConfig:
    """Attributes:
    base: the segmenter whose masks are turned into boxes (a name of ``SEGMENTERS``, not ``box``).
    base_config: mapping for that segmenter (``None``: its defaults).
    """

    base: str = "oracle"
    base_config: Any = None

    def __post_init__(self):
        if self.base in ("box", "vlm-coarse"):
            raise ConfigError(f"segmenter_config.base = {self.base!r}: expected a mask segmenter (oracle, sam3)")
        SEGMENTERS.get(self.base)


def box_mask(mask: np.ndarray) -> np.ndarray:
    """The filled axis-aligned box of a mask (an empty mask stays empty)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    out = np.zeros(mask.shape, dtype=bool)
    if rows.size and cols.size:
        out[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1] = True
    return out


class _Wrapper(Segmenter):
    """A segmenter built on a base segmenter's masks."""

    def __init__(self, config: Any = None):
        super().__init__(config)
        self.base = make_segmenter(self.config.base, self.config.base_config, where="policy_config.segmenter_config.base_config")
        self.privileged = self.base.privileged

    def reset(self, episode_id: str, truth=None) -> None:
        super().reset(episode_id, truth)
        self.base.reset(episode_id, truth)

    def input_image(self, obs):
        return self.base.input_image(obs)


@SEGMENTERS.register("box")
class BoxSegmenter(_Wrapper):
    name = "box"
    Config = WrapConfig
    localization = "box"

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return (*self.base.stand_ins, "localization: 2-D box of each mask (depth inside the box)")

    def segment(self, obs, labels: tuple[str, ...]) -> list[Segment]:
        return [replace(s, mask=box_mask(s.mask)) if s.mask is not None else s for s in self.base.segment(obs, labels)]
