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
    """Resample index matrices (rows of ``n`` draws) totalling ``n_boot`` rows, in bounded blocks.

    int32 holds the same values as int64 (numpy draws both through its 32-bit generator when n < 2**32)
    in half the memory."""
    rows = max(1, _MAX_DRAW // max(n, 1))
    dtype = np.int32 if n < 2**31 else np.int64
    for start in range(0, n_boot, rows):
        yield rng.integers(0, n, size=(min(rows, n_boot - start), n), dtype=dtype)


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
    # row chunks of each drawn block: each row's mean is the same reduction whatever the chunk
    boots = np.concatenate([finite[idx[r0 : r0 + _COUNT_ROWS]].mean(axis=1)
                            for idx in _index_blocks(rng, finite.size, n_boot) for r0 in range(0, len(idx), _COUNT_ROWS)])
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha])
    return Aggregate(mean, (float(lo), float(hi)), int(finite.size), excluded)


#: bootstrap rows counted per bincount call in :func:`_counts` (bounds its temporaries)
_COUNT_ROWS = 64


def _counts(idx: np.ndarray, n: int) -> np.ndarray:
    """(rows, n) float64: how often each episode is drawn in each resample row of ``idx``, counted a
    chunk of rows at a time into a float array (12 bytes per (resample, episode) at the peak, not the 32
    of offsetting, bincounting and converting the whole int64 matrix)."""
    counts = np.empty((len(idx), n))
    for r0 in range(0, len(idx), _COUNT_ROWS):
        block = idx[r0 : r0 + _COUNT_ROWS]
        k = len(block)
        flat = (block + (np.arange(k, dtype=np.int64) * n)[:, None]).ravel()
        counts[r0 : r0 + k] = np.bincount(flat, minlength=k * n).reshape(k, n)
    return counts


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
    boots = np.concatenate([_counts(idx, n) @ V.T / n for idx in _index_blocks(rng, n, n_boot)])  # (n_boot, metrics)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [alpha, 1.0 - alpha], axis=0)
    for col, k in enumerate(same):
        out[k] = Aggregate(float(V[col].mean()), (float(lo[col]), float(hi[col])), n, 0)
    return {k: out[k] for k in values}
