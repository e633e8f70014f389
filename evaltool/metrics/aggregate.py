"""Aggregation: means over episodes with a finite value, seeded bootstrap 95% intervals, counts.

A non-finite per-episode value never poisons an aggregate: it is excluded and counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: most resample indices drawn at once (int64): larger bootstraps are drawn in consecutive blocks, so
#: memory stays bounded (~128 MB) however many resamples are asked for; below it one draw, as before
_MAX_DRAW = 1 << 24


def _index_blocks(rng: np.random.Generator, n: int, n_boot: int):
    """Resample index matrices (rows of ``n`` draws) totalling ``n_boot`` rows, in bounded blocks."""
    rows = max(1, _MAX_DRAW // max(n, 1))
    for start in range(0, n_boot, rows):
        yield rng.integers(0, n, size=(min(rows, n_boot - start), n))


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
    boots = np.concatenate([finite[idx].mean(axis=1) for idx in _index_blocks(rng, finite.size, n_boot)])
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
    blocks = []
    for idx in _index_blocks(rng, n, n_boot):
        b = len(idx)
        counts = np.bincount((idx + (np.arange(b) * n)[:, None]).ravel(), minlength=b * n).reshape(b, n)
        blocks.append(counts @ V.T / n)
    boots = np.concatenate(blocks)  # (n_boot, metrics)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha], axis=0)
    for col, k in enumerate(same):
        out[k] = Aggregate(float(V[col].mean()), (float(lo[col]), float(hi[col])), n, 0)
    return {k: out[k] for k in values}
