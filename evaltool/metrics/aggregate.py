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


def aggregate_many(values: dict[str, np.ndarray], *, n_boot: int = 1000, seed: int = 0, level: float = 0.95) -> dict[str, Aggregate]:
    """:func:`aggregate` for several metrics over the same episodes.

    Metrics whose values are all finite share one set of bootstrap resamples (a paired bootstrap,
    computed as one resample-count matrix times the value matrix); the others are resampled alone.
    Each result equals what :func:`aggregate` gives for that metric with the same seed.
    """
    out: dict[str, Aggregate] = {}
    complete = [k for k, v in values.items() if np.isfinite(v).all() and v.size > 1]
    for k in values:
        if k not in complete:
            out[k] = aggregate(values[k], n_boot=n_boot, seed=seed, level=level)
    if not complete:
        return out
    n = values[complete[0]].size
    same = [k for k in complete if values[k].size == n]
    for k in complete:
        if k not in same:
            out[k] = aggregate(values[k], n_boot=n_boot, seed=seed, level=level)
    V = np.stack([np.asarray(values[k], dtype=float) for k in same])
    if n_boot <= 0:
        for k, row in zip(same, V, strict=True):
            m = float(row.mean())
            out[k] = Aggregate(m, (m, m), n, 0)
        return out
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    counts = np.bincount((idx + (np.arange(n_boot) * n)[:, None]).ravel(), minlength=n_boot * n).reshape(n_boot, n)
    boots = counts @ V.T / n  # (n_boot, metrics)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha], axis=0)
    for col, k in enumerate(same):
        out[k] = Aggregate(float(V[col].mean()), (float(lo[col]), float(hi[col])), n, 0)
    return {k: out[k] for k in values}
