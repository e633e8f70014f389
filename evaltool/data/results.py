"""Metric results: per-episode rows and the aggregate of a scoring run."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

RESULT_SCHEMA_VERSION = 1


def finite_or_none(value: Any) -> Any:
    """JSON-safe value: a NaN or infinite float becomes ``None``; anything else is returned as is."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


@dataclass(frozen=True)
class EpisodeResult:
    """Metric values of one episode (``float('nan')`` where a value could not be computed).

    ``sources`` says what the values stand on: ``distance`` (``logged`` or the provider), ``d0_source``
    (SPL's d0: ``info.geodesic_distance`` or the distance source) and ``dtw``. ``keys`` are the episode's
    grouping keys where known (``scene_id``, ``split``, ``language``: ``score --by``).
    """

    episode_id: str
    metrics: dict[str, float]
    sources: dict[str, str] = field(default_factory=dict)
    keys: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class ScoreResult:
    """The aggregate of one scoring run.

    ``metrics`` holds means over the episodes with a finite value; ``ci95`` the seeded bootstrap
    95% interval of each mean; ``excluded`` how many episodes had a non-finite value per metric.
    Rates are fractions in [0, 1]; distances are metres. ``d0`` says where SPL's d0 came from
    (``info.geodesic_distance``, the distance source, or both joined by ``+``); ``distance_note`` is the
    lower-bound note when distances to the goal are Euclidean (also in ``notes``).
    """

    episodes: int
    distance: str
    dtw: str
    metrics: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    excluded: dict[str, int]
    per_episode: list[EpisodeResult] = field(default_factory=list)
    subset: bool = False
    notes: list[str] = field(default_factory=list)
    bootstrap: dict[str, Any] = field(default_factory=dict)
    d0: str = "info.geodesic_distance"
    distance_note: str | None = None

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "schema_version": RESULT_SCHEMA_VERSION,
            "episodes": self.episodes,
            "distance": self.distance,
            "dtw": self.dtw,
            "d0": self.d0,
            "subset": self.subset,
            "metrics": self.metrics,
            "ci95": {k: [lo, hi] for k, (lo, hi) in self.ci95.items()},
            "excluded": self.excluded,
            "bootstrap": self.bootstrap,
            "notes": self.notes,
        }
