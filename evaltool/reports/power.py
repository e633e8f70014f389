"""Power of the exact McNemar test the tables use for SR (:func:`evaltool.reports.stats.mcnemar_exact`).

The model: over ``n`` paired episodes each pair is discordant with probability ``psi`` (one run
succeeded, the other did not), and ``delta`` is the SR difference (``P[only the row] - P[only the
default]``, so ``|delta| <= psi``). The number of discordant pairs is ``D ~ Binomial(n, psi)``; given
``D = d`` the pairs won by the row are ``Binomial(d, (psi + delta) / (2 psi))``, and the test rejects
when ``2 P[X <= min(b, c)] < alpha`` with ``X ~ Binomial(d, 1/2)``.

- :func:`mcnemar_power`: the exact conditional power, summed over the binomial ``D`` (Connor's
  normal approximation, 1987, where more than :data:`EXACT_MAX_DISCORDANT` discordant pairs are
  expected, and the exact sum would be large and agrees with it).
- :func:`episodes_to_detect`: the fewest episodes at which that power reaches :data:`POWER`.
- :func:`min_detectable`: the smallest ``|delta|`` detected with power :data:`POWER` at ``n``.
- :func:`row_power`: both from a row's discordant pairs against the default (``psi`` observed; with no
  discordant pair yet, :data:`DISCORDANT` assumed, and said).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from evaltool.errors import ConfigError
from evaltool.reports.stats import ALPHA

#: the power the tables report against (and ``--detect`` plans for)
POWER = 0.8
#: the discordant-pair rate assumed where none is observed (``--discordant``'s default)
DISCORDANT = 0.3
#: above this many expected discordant pairs (n * psi), Connor's normal approximation
EXACT_MAX_DISCORDANT = 2000
#: at most this many (d, b) terms per block of the exact sum (memory bound)
_BLOCK = 2_000_000
#: the largest episode count :func:`episodes_to_detect` reports
MAX_EPISODES = 10**9

METHOD = (f"exact McNemar, alpha {ALPHA} two-sided, power {POWER}: exact conditional power over the binomial "
          f"number of discordant pairs (Connor 1987 normal approximation above {EXACT_MAX_DISCORDANT} expected discordant pairs)")


def _check(psi: float, delta: float) -> None:
    if not (isinstance(psi, (int, float)) and math.isfinite(psi) and 0 < psi <= 1):
        raise ConfigError(f"discordant rate = {psi!r}: expected a share in (0, 1]")
    if not (isinstance(delta, (int, float)) and math.isfinite(delta) and abs(delta) <= psi):
        raise ConfigError(f"SR difference = {delta!r}: expected |difference| <= the discordant rate {psi}")


def _log_fact(n: int) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.log(np.arange(1, n + 1, dtype=float)))])


def _normal_power(n: int, psi: float, delta: float, alpha: float) -> float:
    z = NormalDist().inv_cdf(1 - alpha / 2)
    spread = math.sqrt(max(psi - delta * delta, 1e-300))
    return NormalDist().cdf((math.sqrt(n) * abs(delta) - z * math.sqrt(psi)) / spread)


def mcnemar_power(n: int, psi: float, delta: float, alpha: float = ALPHA) -> float:
    """The probability that exact McNemar rejects at ``alpha`` over ``n`` pairs with discordant rate
    ``psi`` and SR difference ``delta``."""
    _check(psi, delta)
    if n < 1:
        return 0.0
    if n * psi > EXACT_MAX_DISCORDANT:
        return _normal_power(n, psi, delta, alpha)
    q = min(max((psi + abs(delta)) / (2 * psi), 1e-15), 1 - 1e-15)
    lf = _log_fact(n)
    d_all = np.arange(n + 1)
    if psi < 1:
        p_d = np.exp(lf[n] - lf[d_all] - lf[n - d_all] + d_all * math.log(psi) + (n - d_all) * math.log1p(-psi))
    else:  # every pair discordant
        p_d = (d_all == n).astype(float)
    keep = np.nonzero(p_d > 1e-16)[0]
    total = 0.0
    d = np.arange(keep[0], keep[-1] + 1)
    kmax = int(d[-1]) // 2 + 1
    rows = max(1, _BLOCK // (kmax + 1))
    b = np.arange(kmax + 1)
    for start in range(0, len(d), rows):
        dd = d[start:start + rows, None]
        ok = b[None, :] <= dd
        log_c = np.where(ok, lf[dd] - lf[b[None, :]] - lf[np.where(ok, dd - b[None, :], 0)], -np.inf)
        half = np.cumsum(np.exp(log_c - dd * math.log(2)), axis=1)
        k = (2 * half < alpha).sum(axis=1) - 1  # the largest min(b, c) that rejects (-1: none)
        up = np.cumsum(np.exp(log_c + b * math.log(q) + (dd - b) * math.log1p(-q)), axis=1)
        down = np.cumsum(np.exp(log_c + b * math.log1p(-q) + (dd - b) * math.log(q)), axis=1)
        idx = np.maximum(k, 0)[:, None]
        cond = np.where(k >= 0, np.take_along_axis(up, idx, 1)[:, 0] + np.take_along_axis(down, idx, 1)[:, 0], 0.0)
        total += float((p_d[dd[:, 0]] * cond).sum())
    return min(total, 1.0)


def _normal_n(psi: float, delta: float, alpha: float, power: float) -> float:
    za, zb = NormalDist().inv_cdf(1 - alpha / 2), NormalDist().inv_cdf(power)
    return (za * math.sqrt(psi) + zb * math.sqrt(psi - delta * delta)) ** 2 / (delta * delta)


def episodes_to_detect(delta: float, psi: float = DISCORDANT, *, alpha: float = ALPHA, power: float = POWER) -> int | None:
    """The fewest episodes (searched upward from Connor's normal count, then bisected) at which exact
    McNemar detects ``|delta|`` with ``power``; ``None`` when ``delta`` is 0 or more than
    :data:`MAX_EPISODES` would be needed."""
    _check(psi, delta)
    delta = abs(delta)
    if delta == 0:
        return None
    n0 = max(1, math.ceil(_normal_n(psi, delta, alpha, power)))
    if n0 > MAX_EPISODES:
        return None
    if n0 * psi > EXACT_MAX_DISCORDANT:
        return n0
    hi = n0
    while mcnemar_power(hi, psi, delta, alpha) < power:
        hi = math.ceil(hi * 1.25) + 1
        if hi > MAX_EPISODES:
            return None
    lo = min(hi - 1, int(n0 * 0.9))
    while lo > 0 and mcnemar_power(lo, psi, delta, alpha) >= power:
        lo = int(lo * 0.8)
    while hi - lo > 1:  # power(lo) < power <= power(hi)
        mid = (lo + hi) // 2
        if mcnemar_power(mid, psi, delta, alpha) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def min_detectable(n: int, psi: float = DISCORDANT, *, alpha: float = ALPHA, power: float = POWER) -> float | None:
    """The smallest SR difference ``|delta| <= psi`` exact McNemar detects with ``power`` over ``n``
    episodes (bisection to 1e-4); ``None`` when not even ``|delta| = psi`` (every discordant pair one
    way) reaches it."""
    _check(psi, 0.0)
    if n < 1 or mcnemar_power(n, psi, psi, alpha) < power:
        return None
    lo, hi = 0.0, psi
    while hi - lo > 1e-4:
        mid = (lo + hi) / 2
        if mcnemar_power(n, psi, mid, alpha) >= power:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True)
class RowPower:
    """A row's SR power against the default over ``n`` episodes with ``b`` / ``c`` discordant pairs."""

    n: int
    b: int
    c: int
    psi: float
    assumed: bool  # no discordant pair: psi is :data:`DISCORDANT`
    observed: float  # (b - c) / n
    mdd: float | None  # the minimum detectable SR difference at n
    n_needed: int | None  # the episodes that would detect the observed difference (None: no difference)

    def text(self) -> str:
        share = (f"ψ={self.psi:.2f} assumed (no discordant pair yet)" if self.assumed
                 else f"ψ={self.psi:.2f} observed")
        mdd = "none reachable" if self.mdd is None else f"±{100 * self.mdd:.1f} points"
        if self.observed == 0:
            need = "no observed difference to detect"
        elif self.n_needed is None:
            need = f"the observed {100 * self.observed:+.1f} points would need more than {MAX_EPISODES:,} episodes"
        else:
            need = f"the observed {100 * self.observed:+.1f} points would need {self.n_needed:,} episodes"
        return f"n={self.n}, b={self.b}, c={self.c}, {share}: minimum detectable SR difference {mdd}; {need}"


def row_power(n: int, b: int, c: int, *, discordant: float = DISCORDANT) -> RowPower:
    """:class:`RowPower` from a row's discordant pairs: ``psi = (b + c) / n``, or ``discordant`` with none."""
    assumed = b + c == 0
    psi = discordant if assumed else (b + c) / n
    observed = (b - c) / n if n else 0.0
    return RowPower(n, b, c, psi, assumed, observed, min_detectable(n, psi),
                    episodes_to_detect(observed, psi) if observed else None)


def detect_episodes(detect: float, discordant: float = DISCORDANT) -> int | None:
    """The episode count for ``--detect``: :func:`episodes_to_detect` after checking both values
    (``None``: more than :data:`MAX_EPISODES`, i.e. every episode)."""
    for name, v, what in (("detect", detect, "an SR difference"), ("discordant", discordant, "a share of discordant pairs")):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0 < v < 1):
            raise ConfigError(f"{name} = {v!r}: expected {what} in (0, 1), exclusive")
    if detect > discordant:
        raise ConfigError(f"detect = {detect!r} exceeds discordant = {discordant!r}: an SR difference cannot exceed "
                          "the share of discordant pairs (raise --discordant)")
    return episodes_to_detect(detect, discordant)
