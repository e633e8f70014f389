"""Aggregation: means over episodes with a finite value, seeded bootstrap 95% intervals, counts.

A non-finite per-episode value never poisons an aggregate: it is excluded and counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Aggregate:
    mean: float
    ci95: tuple[float, float]
    n: int
    excluded: int


def aggregate(values: np.ndarray, *, n_boot: int = 1000, seed: int = 0, level: float = 0.95) -> Aggregate:
    """Mean and percentile-bootstrap interval of the finite entries of ``values``."""
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    excluded = int(v.size - finite.size)
    if finite.size == 0:
        return Aggregate(float("nan"), (float("nan"), float("nan")), 0, excluded)
    mean = float(finite.mean())
    if finite.size == 1 or n_boot <= 0:
        return Aggregate(mean, (mean, mean), int(finite.size), excluded)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, finite.size, size=(n_boot, finite.size))
    boots = finite[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha])
    return Aggregate(mean, (float(lo), float(hi)), int(finite.size), excluded)
