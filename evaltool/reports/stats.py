"""Statistics for comparing runs from per-episode values (numpy + stdlib only).

- :func:`bootstrap_ci`: the 95% percentile bootstrap interval of a mean (none from fewer than 2
  values or 0 resamples: a point is never an interval).
- :func:`paired_bootstrap`: the mean difference of two runs over their shared episodes and its 95%
  interval (episodes resampled in pairs): a size, not a test.
- :func:`mcnemar_exact`: the exact (binomial) two-sided McNemar test of two success indicators.
- :func:`wilcoxon_signed_rank`: the two-sided Wilcoxon signed-rank test of paired continuous values
  (zero differences dropped, mid-ranks for ties; exact null distribution up to
  :data:`WILCOXON_EXACT_MAX` non-zero differences, the tie-corrected normal approximation above).
- :func:`paired_test`: the test a metric gets (McNemar for SR/OSR, Wilcoxon otherwise) and its
  verdict at :data:`ALPHA`: "yes" only when the test rejects; "too few episodes" below the smallest
  episode count at which it can reject (:func:`min_rejectable_n`).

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
    if len(v) < 2 or n_boot <= 0:
        return None
    means = _boot_means(v, n_boot, seed)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def bootstrap_ratio_ci(num, den, *, n_boot: int = N_BOOT, seed: int = 0) -> tuple[float, float] | None:
    """The 95% percentile bootstrap interval of sum(num) / sum(den), episodes resampled together."""
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    n = len(num)
    if n < 2 or n_boot <= 0 or den.sum() <= 0:
        return None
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
    """``b - a`` over ``n`` shared episodes: the mean and its 95% interval (``None`` below 2 episodes)."""

    n: int
    mean: float
    ci95: tuple[float, float] | None


def _shared(a: dict[str, float | None], b: dict[str, float | None]) -> list[str]:
    """The episodes both have with finite values, sorted."""
    return sorted(k for k in a.keys() & b.keys()
                  if a[k] is not None and b[k] is not None and math.isfinite(a[k]) and math.isfinite(b[k]))


def paired_bootstrap(a: dict[str, float], b: dict[str, float], *, n_boot: int = N_BOOT, seed: int = 0) -> PairedDiff | None:
    """The paired difference ``b - a`` over the episodes both have with finite values."""
    shared = _shared(a, b)
    if not shared:
        return None
    d = np.array([b[k] - a[k] for k in shared], dtype=float)
    return PairedDiff(len(shared), float(d.mean()), bootstrap_ci(d, n_boot=n_boot, seed=seed))


@dataclass(frozen=True)
class McNemar:
    """Discordant pairs: ``b`` = only the second run succeeded, ``c`` = only the first; exact p."""

    b: int
    c: int
    p: float


def mcnemar_exact(a: dict[str, float], b: dict[str, float]) -> McNemar | None:
    """Exact McNemar test of two runs' success indicators (1/0) over their shared episodes:
    p = min(1, 2 * P[X <= min(b, c)]) with X ~ Binomial(b + c, 1/2)."""
    shared = _shared(a, b)
    if not shared:
        return None
    only_b = sum(1 for k in shared if b[k] >= 0.5 > a[k])
    only_a = sum(1 for k in shared if a[k] >= 0.5 > b[k])
    n = only_a + only_b
    if n == 0:
        return McNemar(only_b, only_a, 1.0)
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2.0**n
    return McNemar(only_b, only_a, min(1.0, 2.0 * tail))


#: the paired tests' significance level
ALPHA = 0.05
#: the Wilcoxon test's null distribution is enumerated exactly up to this many non-zero differences
WILCOXON_EXACT_MAX = 200
#: differences at most this large (absolute) count as zero; magnitudes are compared at this resolution
_ZERO = 1e-12


def min_rejectable_n(alpha: float = ALPHA) -> int:
    """The fewest paired episodes at which exact McNemar or the exact Wilcoxon signed-rank test can
    reject at ``alpha``: both have smallest two-sided p = 2 / 2^n (every pair one way), so the n
    with 2^(1 - n) < alpha (6 at alpha 0.05: p = 1/32 = 0.031; at 5 the smallest p is 0.0625)."""
    n = 1
    while 2.0 ** (1 - n) >= alpha:
        n += 1
    return n


@dataclass(frozen=True)
class Wilcoxon:
    """Signed-rank statistic ``w_plus`` (sum of the ranks of the positive differences) over ``m``
    non-zero differences, two-sided ``p``, and whether the null distribution was exact."""

    m: int
    w_plus: float
    p: float
    exact: bool


def wilcoxon_signed_rank(a: dict[str, float | None], b: dict[str, float | None]) -> Wilcoxon | None:
    """Two-sided Wilcoxon signed-rank test of ``b - a`` over the shared finite episodes (Wilcoxon's
    zero handling: zero differences dropped; ties get mid-ranks). Exact: every one of the 2^m sign
    assignments of the ranks equally likely, p = min(1, 2 min(P[W+ <= w], P[W+ >= w])), counted by a
    recursion over doubled ranks (integers); above :data:`WILCOXON_EXACT_MAX` the normal
    approximation with the tie correction and a continuity correction of 1/2."""
    shared = _shared(a, b)
    if not shared:
        return None
    d = np.array([b[k] - a[k] for k in shared], dtype=float)
    d = d[np.abs(d) > _ZERO]
    m = len(d)
    if m == 0:
        return Wilcoxon(0, 0.0, 1.0, True)
    mag = np.round(np.abs(d) / _ZERO) * _ZERO  # equal magnitudes at the zero's resolution tie
    order = np.argsort(mag, kind="stable")
    ranks2 = np.empty(m, dtype=np.int64)  # doubled mid-ranks: integers
    sorted_mag = mag[order]
    start = 0
    while start < m:
        end = start
        while end + 1 < m and sorted_mag[end + 1] == sorted_mag[start]:
            end += 1
        ranks2[order[start:end + 1]] = start + end + 2  # 2 * mean of ranks start+1 .. end+1
        start = end + 1
    w2 = int(ranks2[d > 0].sum())
    total2 = int(ranks2.sum())
    if m <= WILCOXON_EXACT_MAX:
        dist = np.zeros(total2 + 1)
        dist[0] = 1.0
        for r in ranks2:  # each rank in W+ or not, probability 1/2 each
            shifted = np.zeros_like(dist)
            shifted[r:] = dist[:-r]
            dist = 0.5 * (dist + shifted)
        lower, upper = float(dist[: w2 + 1].sum()), float(dist[w2:].sum())
        return Wilcoxon(m, w2 / 2, min(1.0, 2.0 * min(lower, upper)), True)
    mean = total2 / 4
    # tie correction: sum over tie groups of (t^3 - t) / 48
    _, counts = np.unique(ranks2, return_counts=True)
    var = m * (m + 1) * (2 * m + 1) / 24 - float(((counts**3 - counts) / 48).sum())
    z = max(abs(w2 / 2 - mean) - 0.5, 0.0) / math.sqrt(var) if var > 0 else 0.0
    return Wilcoxon(m, w2 / 2, min(1.0, math.erfc(z / math.sqrt(2))), False)


#: metrics whose per-episode values are 0/1 indicators: exact McNemar
BINARY = frozenset({"sr", "osr"})


@dataclass(frozen=True)
class PairedTest:
    """A paired test of one metric over ``n`` shared episodes: its name, p (``None`` when there is
    nothing to test), what it counted, and the verdict at :data:`ALPHA`."""

    name: str
    n: int
    p: float | None
    detail: str

    @property
    def min_n(self) -> int:
        return min_rejectable_n(ALPHA)

    @property
    def verdict(self) -> str:
        """"yes" (the test rejects at ALPHA), "no", or "too few episodes" (below :attr:`min_n`)."""
        if self.n < self.min_n:
            return "too few episodes"
        return "yes" if self.p is not None and self.p < ALPHA else "no"

    @property
    def distinguishable(self) -> bool:
        return self.verdict == "yes"

    def text(self) -> str:
        p = "" if self.p is None else f" p={self.p:.3f}"
        why = f" (n={self.n} < {self.min_n})" if self.verdict == "too few episodes" else ""
        return f"{self.name}{p} ({self.detail}); distinguishable: {self.verdict}{why}"


def paired_test(metric: str, a: dict[str, float | None], b: dict[str, float | None]) -> PairedTest | None:
    """Exact McNemar for the 0/1 metrics of :data:`BINARY`, the Wilcoxon signed-rank test otherwise;
    ``None`` without a shared finite episode."""
    n = len(_shared(a, b))
    if n == 0:
        return None
    if metric in BINARY:
        mc = mcnemar_exact(a, b)
        assert mc is not None
        return PairedTest("exact McNemar", n, mc.p, f"b={mc.b}, c={mc.c}, n={n}")
    w = wilcoxon_signed_rank(a, b)
    assert w is not None
    name = "Wilcoxon signed-rank" + ("" if w.exact else " (normal approx.)")
    return PairedTest(name, n, w.p, f"{w.m} non-zero of n={n}")


def sr_half_width(n: int, p: float = 0.5) -> float:
    """The normal-approximation 95% half-width of a success rate ``p`` over ``n`` episodes."""
    return 1.96 * math.sqrt(p * (1 - p) / n) if n > 0 else float("inf")
