"""Bootstrap intervals, the paired bootstrap, and the paired tests behind "distinguishable": exact
McNemar and the Wilcoxon signed-rank test, checked against p-values computed here independently
(binomial sums by hand; every sign assignment enumerated)."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

from evaltool.reports import stats


def _pairs(a_vals, b_vals):
    return ({str(i): float(v) for i, v in enumerate(a_vals)}, {str(i): float(v) for i, v in enumerate(b_vals)})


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


def test_the_smallest_n_at_which_the_tests_can_reject():
    # every pair one way: two-sided p = 2 / 2^n; 5 pairs give 0.0625 > 0.05, 6 give 0.03125
    assert stats.min_rejectable_n(0.05) == 6
    assert stats.min_rejectable_n(0.01) == 8  # 2/128 = 0.0156 > 0.01, 2/256 = 0.0078
    for n in (5, 6):
        t = stats.paired_test("sr", *_pairs([1] * n, [0] * n))
        assert t.p == pytest.approx(2 / 2**n)
    assert stats.paired_test("sr", *_pairs([1] * 5, [0] * 5)).verdict == "too few episodes"
    assert stats.paired_test("sr", *_pairs([1] * 6, [0] * 6)).verdict == "yes"


@pytest.mark.parametrize("a_vals, b_vals, p, verdict", [
    ([1, 1, 1], [0, 0, 0], 0.25, "too few episodes"),  # the ΔSR -100 at n=3
    ([1], [0], 1.0, "too few episodes"),  # ... and at n=1
    ([1] * 6, [0] * 6, 2 / 64, "yes"),
    ([1] * 8, [0] * 7 + [1], 2 / 128, "yes"),  # 7 discordant one way, one concordant pair
    ([1] * 7 + [0], [0] * 7 + [1], 2 * (1 + 8) / 256, "no"),  # b=1, c=7: p = 2 (C(8,0) + C(8,1)) / 2^8
    ([1, 0] * 5, [0, 1] * 5, 1.0, "no"),  # 5 each way
])
def test_mcnemar_verdicts_on_hand_made_outcomes(a_vals, b_vals, p, verdict):
    t = stats.paired_test("sr", *_pairs(a_vals, b_vals))
    assert t.name == "exact McNemar" and t.p == pytest.approx(p) and t.verdict == verdict
    assert t.distinguishable == (verdict == "yes")
    assert f"distinguishable: {verdict}" in t.text() and "exact McNemar" in t.text()


def _brute_wilcoxon(d):
    """Two-sided exact p of the signed-rank statistic, every sign assignment enumerated (zeros dropped,
    mid-ranks for ties), in exact fractions."""
    d = [x for x in d if x != 0]
    mags = sorted(abs(x) for x in d)
    rank = {}
    for v in set(mags):
        pos = [i + 1 for i, x in enumerate(mags) if x == v]
        rank[v] = Fraction(sum(pos), len(pos))
    r = [rank[abs(x)] for x in d]
    w = sum(ri for ri, x in zip(r, d, strict=True) if x > 0)
    all_w = [sum(ri for ri, s in zip(r, signs, strict=True) if s) for signs in itertools.product((0, 1), repeat=len(d))]
    lower = Fraction(sum(1 for x in all_w if x <= w), len(all_w))
    upper = Fraction(sum(1 for x in all_w if x >= w), len(all_w))
    return min(Fraction(1), 2 * min(lower, upper))


@pytest.mark.parametrize("d", [
    [0.5, 1.25, 2.0, 3.5, 4.0, 5.5],  # all positive, distinct: p = 2/64
    [0.5, -1.25, 2.0, 3.5, 4.0, 5.5, 6.0, -0.25],
    [1.0, 1.0, -1.0, 2.0, 2.0, 3.0, -0.5, 4.0, 0.0, 0.0],  # ties and zeros
    [-0.125] * 4 + [0.25, 0.375, -0.5, 0.75, 1.0, -1.5, 2.0],
    [3.0, -3.0, 3.0, -3.0, 1.0],  # one tie group of four
])
def test_wilcoxon_matches_the_enumerated_distribution(d):
    a = [10.0] * len(d)
    b = [10.0 + x for x in d]
    w = stats.wilcoxon_signed_rank(*_pairs(a, b))
    assert w.exact and w.m == sum(1 for x in d if x != 0)
    assert w.p == pytest.approx(float(_brute_wilcoxon(d)), abs=1e-12)


def test_wilcoxon_hand_values_and_verdicts():
    up6 = [0.5, 1.25, 2.0, 3.5, 4.0, 5.5]
    t = stats.paired_test("spl", *_pairs([0.0] * 6, up6))
    assert t.name == "Wilcoxon signed-rank" and t.p == pytest.approx(2 / 64) and t.verdict == "yes"
    t = stats.paired_test("ne", *_pairs([0.0] * 5, up6[:5]))
    assert t.p == pytest.approx(2 / 32) and t.verdict == "too few episodes"
    # W+ = 1 (only the smallest magnitude positive), n=6: P[W+ <= 1] = 2/64, p = 4/64
    t = stats.paired_test("ndtw", *_pairs([0.0] * 6, [0.5, -1.25, -2.0, -3.5, -4.0, -5.5]))
    assert t.p == pytest.approx(4 / 64) and t.verdict == "no"
    # identical runs: every difference zero, nothing to reject
    same = stats.paired_test("spl", *_pairs(up6, up6))
    assert same.p == 1.0 and same.verdict == "no" and "(0 non-zero of n=6)" in same.text()


def test_wilcoxon_normal_approximation_beyond_the_exact_limit():
    rng = np.random.default_rng(3)
    m = stats.WILCOXON_EXACT_MAX + 50
    d = rng.permutation(np.arange(1, m + 1)) * np.where(rng.random(m) < 0.7, 1.0, -1.0)  # distinct magnitudes
    w = stats.wilcoxon_signed_rank(*_pairs(np.zeros(m), d))
    ranks = np.abs(d)
    w_plus = ranks[d > 0].sum()
    mean, var = m * (m + 1) / 4, m * (m + 1) * (2 * m + 1) / 24
    z = (abs(w_plus - mean) - 0.5) / math.sqrt(var)
    assert not w.exact and w.w_plus == w_plus and w.p == pytest.approx(math.erfc(z / math.sqrt(2)), rel=1e-12)
    assert stats.paired_test("spl", *_pairs(np.zeros(m), d)).name == "Wilcoxon signed-rank (normal approx.)"


def test_bootstrap_ci_is_seeded_and_covers_the_mean():
    v = [0, 1] * 50
    lo, hi = stats.bootstrap_ci(v, seed=0)
    assert (lo, hi) == stats.bootstrap_ci(v, seed=0)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(2 * 1.96 * math.sqrt(0.25 / 100), abs=0.03)
    assert stats.bootstrap_ci([]) is None


def test_a_point_is_never_an_interval():
    assert stats.bootstrap_ci([float("nan"), 2.0]) is None  # one finite value
    assert stats.bootstrap_ci([1.0, 2.0, 3.0], n_boot=0) is None
    assert stats.bootstrap_ratio_ci([1.0], [2.0]) is None
    assert stats.bootstrap_ratio_ci([1.0, 2.0], [2.0, 2.0], n_boot=0) is None
    d = stats.paired_bootstrap({"1": 1.0}, {"1": 0.0})
    assert d.n == 1 and d.mean == -1.0 and d.ci95 is None


def test_paired_bootstrap_uses_shared_episodes_only():
    a = {"1": 1.0, "2": 1.0, "3": 0.0, "4": 1.0}
    b = {"1": 0.0, "2": 0.0, "3": 0.0, "5": 1.0}
    d = stats.paired_bootstrap(a, b)
    assert d.n == 3 and d.mean == pytest.approx(-2 / 3) and d.ci95[1] <= 0
    same = stats.paired_bootstrap(a, a)
    assert same.mean == 0 and same.ci95 == (0.0, 0.0)
