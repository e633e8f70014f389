"""Statistics for comparing runs from per-episode values (numpy + stdlib only).

- :func:`bootstrap_ci`: the 95% percentile bootstrap interval of a mean.
- :func:`paired_bootstrap`: the mean difference of two runs over their shared episodes, its 95%
  interval (episodes resampled in pairs) and whether the interval excludes 0.
- :func:`mcnemar_exact`: the exact (binomial) two-sided McNemar test of two success indicators.

Every bootstrap is seeded (``seed``), so a report is reproducible byte for byte.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: resamples per bootstrap unless told
N_BOOT = 2000
#: at most this many resample x episode draws at once (memory bound, ~8 bytes each)
_CHUNK = 4_000_000


def _boot_means(values: np.ndarray, n_boot: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = len(values)
    per = max(1, _CHUNK // max(n, 1))
    out = []
    for start in range(0, n_boot, per):
        k = min(per, n_boot - start)
        idx = rng.integers(0, n, size=(k, n))
        out.append(values[idx].mean(axis=1))
    return np.concatenate(out)


def bootstrap_ci(values, *, n_boot: int = N_BOOT, seed: int = 0) -> tuple[float, float] | None:
    """The 95% percentile bootstrap interval of the mean of finite ``values`` (``None`` when empty)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return None
    if n_boot <= 0 or len(v) == 1:
        return float(v.mean()), float(v.mean())
    means = _boot_means(v, n_boot, seed)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def bootstrap_ratio_ci(num, den, *, n_boot: int = N_BOOT, seed: int = 0) -> tuple[float, float] | None:
    """The 95% percentile bootstrap interval of sum(num) / sum(den), episodes resampled together."""
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    n = len(num)
    if n == 0 or den.sum() <= 0:
        return None
    if n_boot <= 0 or n == 1:
        r = float(num.sum() / den.sum())
        return r, r
    rng = np.random.default_rng(seed)
    per = max(1, _CHUNK // n)
    ratios = []
    for start in range(0, n_boot, per):
        idx = rng.integers(0, n, size=(min(per, n_boot - start), n))
        d = den[idx].sum(axis=1)
        ok = d > 0
        ratios.append(num[idx].sum(axis=1)[ok] / d[ok])
    r = np.concatenate(ratios)
    if len(r) == 0:
        return None
    lo, hi = np.percentile(r, [2.5, 97.5])
    return float(lo), float(hi)


@dataclass(frozen=True)
class PairedDiff:
    """``b - a`` over ``n`` shared episodes: mean, 95% interval, and whether it excludes 0."""

    n: int
    mean: float
    ci95: tuple[float, float]

    @property
    def distinguishable(self) -> bool:
        return self.ci95[0] > 0 or self.ci95[1] < 0


def paired_bootstrap(a: dict[str, float], b: dict[str, float], *, n_boot: int = N_BOOT, seed: int = 0) -> PairedDiff | None:
    """The paired difference ``b - a`` over the episodes both have with finite values."""
    shared = sorted(k for k in a.keys() & b.keys()
                    if a[k] is not None and b[k] is not None and math.isfinite(a[k]) and math.isfinite(b[k]))
    if not shared:
        return None
    d = np.array([b[k] - a[k] for k in shared], dtype=float)
    ci = bootstrap_ci(d, n_boot=n_boot, seed=seed)
    assert ci is not None
    return PairedDiff(len(shared), float(d.mean()), ci)


@dataclass(frozen=True)
class McNemar:
    """Discordant pairs: ``b`` = only the second run succeeded, ``c`` = only the first; exact p."""

    b: int
    c: int
    p: float


def mcnemar_exact(a: dict[str, float], b: dict[str, float]) -> McNemar | None:
    """Exact McNemar test of two runs' success indicators (1/0) over their shared episodes:
    p = min(1, 2 * P[X <= min(b, c)]) with X ~ Binomial(b + c, 1/2)."""
    shared = [k for k in a.keys() & b.keys() if a[k] is not None and b[k] is not None]
    if not shared:
        return None
    only_b = sum(1 for k in shared if b[k] >= 0.5 > a[k])
    only_a = sum(1 for k in shared if a[k] >= 0.5 > b[k])
    n = only_a + only_b
    if n == 0:
        return McNemar(only_b, only_a, 1.0)
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2.0**n
    return McNemar(only_b, only_a, min(1.0, 2.0 * tail))


def sr_half_width(n: int, p: float = 0.5) -> float:
    """The normal-approximation 95% half-width of a success rate ``p`` over ``n`` episodes."""
    return 1.96 * math.sqrt(p * (1 - p) / n) if n > 0 else float("inf")
