"""Landmark memory M_S settings (the memory itself arrives with the grounding step)."""

from __future__ import annotations

from dataclasses import dataclass

from evaltool.errors import ConfigError

CENTRE_ESTIMATORS = ("bbox", "median", "mean")


@dataclass(frozen=True)
class MemoryConfig:
    """Attributes:
    match_radius: a cluster updates the nearest same-label entry whose centre is within this (m);
        farther, it creates a new entry (same-label instances stay separate).
    min_points: fewest back-projected inlier points a mask needs to update the memory (count).
    max_range: points farther than this from the camera are dropped before clustering (m).
    outlier_mad: points whose distance to the median point exceeds median + outlier_mad * MAD of
        those distances are rejected (unitless; MAD scaled by 1.4826 to a standard deviation).
    centre: cluster centre estimator: ``bbox`` (midpoint of the inliers' trimmed axis-aligned box:
        the box centre when two faces are seen), ``median`` or ``mean`` of the inliers.
    bbox_trim: percent of points trimmed at each end of each axis for ``bbox`` (%).
    reliable_count: observations an entry needs to be reliable (count).
    reliable_spread: largest RMS distance of an entry's observed centres from its centre for it to be
        reliable (m).
    """

    match_radius: float = 1.0
    min_points: int = 20
    max_range: float = 8.0
    outlier_mad: float = 3.0
    centre: str = "bbox"
    bbox_trim: float = 1.0
    reliable_count: int = 2
    reliable_spread: float = 0.25

    def __post_init__(self):
        for name in ("match_radius", "max_range", "outlier_mad", "reliable_spread"):
            v = getattr(self, name)
            if not v > 0:
                raise ConfigError(f"memory.{name} = {v!r}: expected > 0")
        for name in ("min_points", "reliable_count"):
            if getattr(self, name) < 1:
                raise ConfigError(f"memory.{name} = {getattr(self, name)!r}: expected a count >= 1")
        if self.centre not in CENTRE_ESTIMATORS:
            raise ConfigError(f"memory.centre = {self.centre!r}: expected one of {', '.join(CENTRE_ESTIMATORS)}")
        if not 0 <= self.bbox_trim < 50:
            raise ConfigError(f"memory.bbox_trim = {self.bbox_trim!r}: expected a percent in [0, 50)")
