"""Bootstrap intervals, the paired bootstrap and the exact McNemar test."""

from __future__ import annotations

import math

import pytest

from evaltool.reports import stats


def test_mcnemar_exact_values():
    a = {str(i): 1.0 for i in range(10)}
    b = dict(a)
    for i in range(5):
        b[str(i)] = 0.0  # 5 discordant pairs, all one way: p = 2 / 2^5
    m = stats.mcnemar_exact(a, b)
    assert (m.b, m.c) == (0, 5) and m.p == pytest.approx(2 / 32)
    b["0"] = 1.0
    b["9"] = 0.0  # still 5 one way... and none the other
    assert stats.mcnemar_exact(a, b).p == pytest.approx(2 / 32)
    a["0"] = 0.0  # now b=1 (episode 0), c=5 (1-4, 9): p = 2 * (1 + 6) / 2^6
    assert stats.mcnemar_exact(a, b).p == pytest.approx(2 * 7 / 64)
    assert stats.mcnemar_exact(a, a).p == 1.0


def test_bootstrap_ci_is_seeded_and_covers_the_mean():
    v = [0, 1] * 50
    lo, hi = stats.bootstrap_ci(v, seed=0)
    assert (lo, hi) == stats.bootstrap_ci(v, seed=0)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(2 * 1.96 * math.sqrt(0.25 / 100), abs=0.03)
    assert stats.bootstrap_ci([]) is None and stats.bootstrap_ci([float("nan"), 2.0]) == (2.0, 2.0)


def test_paired_bootstrap_uses_shared_episodes_only():
    a = {"1": 1.0, "2": 1.0, "3": 0.0, "4": 1.0}
    b = {"1": 0.0, "2": 0.0, "3": 0.0, "5": 1.0}
    d = stats.paired_bootstrap(a, b)
    assert d.n == 3 and d.mean == pytest.approx(-2 / 3) and d.ci95[1] <= 0
    same = stats.paired_bootstrap(a, a)
    assert same.mean == 0 and not same.distinguishable
