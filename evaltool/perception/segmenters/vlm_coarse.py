"""``vlm-coarse``: a coarse position as a VLM would guess it from the image (the VLM-only row).

From each base mask: the ray through the mask's median pixel (the bearing from the image column and
row) and a range, the median valid depth of the mask's pixels scaled by ``exp(N(0, range_error))``;
the bearing is turned by ``N(0, bearing_error_deg)`` about the camera's vertical axis. The point is
stored without a mask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from evaltool.errors import ConfigError
from evaltool.perception.segmenters import SEGMENTERS, Segment
from evaltool.perception.segmenters.box import WrapConfig, _Wrapper


@dataclass(frozen=True)
class CoarseConfig(WrapConfig):
    """Attributes (besides ``base``, ``base_config``):
    bearing_error_deg: standard deviation of the bearing error (deg).
    range_error: standard deviation of the log range error (unitless; 0.3 ~ +-30 %).
    seed: noise seed (combined with the episode id).
    """

    base: str = "oracle"
    base_config: Any = None
    bearing_error_deg: float = 5.0
    range_error: float = 0.3
    seed: int = 0

    def __post_init__(self):
        super().__post_init__()
        for name in ("bearing_error_deg", "range_error"):
            if getattr(self, name) < 0:
                raise ConfigError(f"segmenter_config.{name} = {getattr(self, name)!r}: expected >= 0")


@SEGMENTERS.register("vlm-coarse")
class CoarseSegmenter(_Wrapper):
    name = "vlm-coarse"
    Config = CoarseConfig
    localization = "coarse"

    @property
    def stand_ins(self) -> tuple[str, ...]:
        c = self.config
        return (*self.base.stand_ins, f"localization: vlm-coarse stand-in (bearing from the mask's image position "
                                      f"+-{c.bearing_error_deg:g} deg, range from its depth x exp(N(0, {c.range_error:g})))")

    def segment(self, obs, labels: tuple[str, ...]) -> list[Segment]:
        c, K = self.config, obs.intrinsics
        depth = np.asarray(obs.depth)
        out = []
        for s in self.base.segment(obs, labels):
            if s.mask is None:
                continue
            vs, us = np.nonzero(s.mask)
            d = depth[vs, us]
            d = d[np.isfinite(d) & (d > 0)]
            if d.size == 0:
                continue
            u, v = float(np.median(us)) + 0.5, float(np.median(vs)) + 0.5
            z = float(np.median(d)) * math.exp(float(self.rng.normal(0.0, c.range_error)))
            p = np.array([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z])
            t = math.radians(float(self.rng.normal(0.0, c.bearing_error_deg)))
            p_cam = np.array([math.cos(t) * p[0] + math.sin(t) * p[2], p[1], -math.sin(t) * p[0] + math.cos(t) * p[2]])
            T = np.asarray(obs.T_world_camera, dtype=float)
            out.append(Segment(s.label, s.score, None, T[:3, :3] @ p_cam + T[:3, 3]))
        return out
