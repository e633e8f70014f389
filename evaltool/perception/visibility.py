"""Settings of the privileged visibility stand-in (the paper's decision model judges visibility)."""

from __future__ import annotations

from dataclasses import dataclass

from evaltool.errors import ConfigError


@dataclass(frozen=True)
class VisibilityConfig:
    """Attributes:
    min_pixels: an object counts as visible when it covers at least this many pixels of the instance
        image (depth resolution; count). Also the truth threshold of trigger precision/recall.
    miss_rate: probability that a visible queried object is judged not visible (0-1).
    false_alarm_rate: probability that a queried label none of whose objects is visible is judged
        visible (0-1).
    seed: seed of the judgement noise (combined with the episode id).
    """

    min_pixels: int = 100
    miss_rate: float = 0.05
    false_alarm_rate: float = 0.02
    seed: int = 0

    def __post_init__(self):
        if self.min_pixels < 1:
            raise ConfigError(f"visibility.min_pixels = {self.min_pixels!r}: expected a count >= 1")
        for name in ("miss_rate", "false_alarm_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"visibility.{name} = {v!r}: expected a probability in [0, 1]")
