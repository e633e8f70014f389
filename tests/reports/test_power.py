"""The power of the tables' exact McNemar test, against a simulation of paired Bernoulli outcomes."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from evaltool.errors import ConfigError
from evaltool.reports import power, stats


def _rejection_rate(n: int, psi: float, delta: float, trials: int, seed: int) -> float:
    """Simulate ``trials`` pairs of runs over ``n`` episodes: the default succeeds with probability
    0.5, the row's outcome is the default's flipped with the probabilities that give discordant rate
    ``psi`` and SR difference ``delta``; each pair is tested with the tables' own exact McNemar."""
    rng = np.random.default_rng(seed)
    p_a = 0.5
    gain = (psi + delta) / 2 / (1 - p_a)  # P[row succeeds | default failed]
    loss = (psi - delta) / 2 / p_a  # P[row fails | default succeeded]
    ids = [str(i) for i in range(n)]
    rejected = 0
    for _ in range(trials):
        a = rng.random(n) < p_a
        u = rng.random(n)
        b = np.where(a, u >= loss, u < gain)
        res = stats.mcnemar_exact(dict(zip(ids, a.astype(float), strict=True)), dict(zip(ids, b.astype(float), strict=True)))
        rejected += res.p < stats.ALPHA
    return rejected / trials


TRIALS = 3000
#: three Monte-Carlo standard errors of a rejection rate of 0.8
MC = 3 * math.sqrt(0.8 * 0.2 / TRIALS)


@pytest.mark.parametrize("psi, delta", [(0.3, 0.12), (0.15, 0.08)])
def test_the_episode_count_detects_the_difference_with_power_0_8(psi, delta):
    n = power.episodes_to_detect(delta, psi)
    assert power.mcnemar_power(n, psi, delta) >= power.POWER > power.mcnemar_power(n - 1, psi, delta) - 0.01
    assert _rejection_rate(n, psi, delta, TRIALS, seed=1) >= power.POWER - MC
    assert _rejection_rate(n // 3, psi, delta, TRIALS, seed=2) < 0.5  # clearly below at a third of it
    # Connor's normal count is near the exact one (the exact test is a little conservative)
    za, zb = 1.959964, 0.841621
    connor = (za * math.sqrt(psi) + zb * math.sqrt(psi - delta**2)) ** 2 / delta**2
    assert connor * 0.9 < n < connor * 1.2


def test_the_minimum_detectable_difference_at_120_episodes():
    mdd = power.min_detectable(120, 0.3)
    assert 0.12 < mdd < 0.17
    assert _rejection_rate(120, 0.3, mdd, TRIALS, seed=3) >= power.POWER - MC
    assert _rejection_rate(120, 0.3, mdd / 2, TRIALS, seed=4) < 0.45
    # and the computed power equals the simulated one within Monte-Carlo error at another point
    assert abs(_rejection_rate(120, 0.3, 0.08, TRIALS, seed=5) - power.mcnemar_power(120, 0.3, 0.08)) < 3 * math.sqrt(0.25 / TRIALS)


def test_no_difference_rejects_at_most_alpha_and_tiny_runs_cannot_detect():
    assert power.mcnemar_power(100, 0.3, 0.0) <= stats.ALPHA
    assert power.min_detectable(10, 0.3) is None  # 3 discordant pairs expected: the test can hardly reject
    assert power.episodes_to_detect(0.0, 0.3) is None
    # large counts: the normal approximation, continuous with the exact sum at the switch
    n = power.episodes_to_detect(0.01, 0.3)
    assert n * 0.3 > power.EXACT_MAX_DISCORDANT and abs(power.mcnemar_power(n, 0.3, 0.01) - power.POWER) < 0.01


def test_a_row_without_discordant_pairs_assumes_the_default_rate():
    p = power.row_power(100, 0, 0)
    assert p.assumed and p.psi == power.DISCORDANT and p.n_needed is None
    assert "ψ=0.30 assumed (no discordant pair yet)" in p.text() and "no observed difference" in p.text()
    q = power.row_power(100, 12, 5)
    assert not q.assumed and q.psi == pytest.approx(0.17) and q.observed == pytest.approx(0.07)
    assert power.mcnemar_power(q.n_needed, 0.17, 0.07) >= power.POWER
    assert f"would need {q.n_needed:,} episodes" in q.text()


@pytest.mark.parametrize("psi, delta", [(0.0, 0.0), (1.5, 0.1), (float("nan"), 0.1), (0.3, 0.4)])
def test_impossible_rates_are_refused(psi, delta):
    with pytest.raises(ConfigError):
        power.mcnemar_power(100, psi, delta)


def test_every_table_format_states_the_power(tmp_path):
    from evaltool.reports.ablation_formats import format_csv, format_latex, format_markdown
    from tests.reports.test_ablation import _table

    t = _table(tmp_path, [1, 1, 1, 0, 1, 1, 0, 0, 1, 1] * 4, [1, 0, 0, 0, 1, 0, 0, 1, 1, 1] * 4)
    want = power.row_power(40, 4, 12)
    md = format_markdown(t)
    assert "alpha 0.05 two-sided, power 0.8" in md
    assert f"- other_row (s): {want.text()}" in md and "±28.2 points" in md
    rows = [r for r in csv.DictReader(io.StringIO(format_csv(t))) if r["metric"].startswith("sr_")]
    got = {r["metric"]: r for r in rows if r["row"] == "other_row"}
    assert float(got["sr_min_detectable_diff"]["value"]) == pytest.approx(want.mdd)
    assert int(got["sr_episodes_to_detect"]["value"]) == want.n_needed
    assert float(got["sr_discordant_share"]["value"]) == pytest.approx(0.4) and got["sr_discordant_share"]["status"] == "observed"
    assert "power 0.8" in got["sr_min_detectable_diff"]["test"]
    tex = format_latex(t)
    assert r"$\pm$28.2 points" in tex and tex.index(r"\end{tabular}") < tex.index(r"$\pm$28.2") < tex.index(r"\caption")
