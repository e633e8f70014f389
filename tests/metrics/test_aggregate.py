import numpy as np
import pytest

from evaltool.metrics.aggregate import aggregate, aggregate_many


def test_excludes_and_counts_non_finite():
    agg = aggregate(np.array([1.0, np.nan, 3.0, np.inf]), n_boot=100, seed=0)
    assert agg.mean == 2.0 and agg.excluded == 2 and agg.n == 2
    assert 1.0 <= agg.ci95[0] <= agg.ci95[1] <= 3.0


def test_all_non_finite_gives_nan_not_an_error():
    agg = aggregate(np.array([np.nan, np.nan]))
    assert np.isnan(agg.mean) and agg.excluded == 2


def test_shared_resamples_equal_the_per_metric_bootstrap():
    rng = np.random.default_rng(5)
    values = {"a": rng.random(300), "b": (rng.random(300) > 0.5).astype(float), "c": np.r_[rng.random(299), np.nan]}
    many = aggregate_many(values, n_boot=400, seed=9)
    for k, v in values.items():
        one = aggregate(v, n_boot=400, seed=9)
        assert many[k].mean == pytest.approx(one.mean)
        assert many[k].ci95 == pytest.approx(one.ci95, rel=1e-12)
        assert many[k].excluded == one.excluded


def test_interval_width_shrinks_with_more_episodes():
    rng = np.random.default_rng(0)
    small = aggregate(rng.random(50), n_boot=1000, seed=1)
    large = aggregate(rng.random(5000), n_boot=1000, seed=1)
    assert (large.ci95[1] - large.ci95[0]) < (small.ci95[1] - small.ci95[0]) / 5


def test_bootstrap_counts_block_by_block_equal_the_whole_int64_matrix():
    from evaltool.metrics.aggregate import _counts, _index_blocks

    for n, n_boot, seed in ((7, 5, 0), (300, 1000, 3), (1001, 130, 9)):
        idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
        whole = np.bincount((idx + (np.arange(n_boot) * n)[:, None]).ravel(), minlength=n_boot * n).reshape(n_boot, n)
        # the counts aggregate_many multiplies, block by block, from its own draws
        counts = np.concatenate([_counts(b, n) for b in _index_blocks(np.random.default_rng(seed), n, n_boot)])
        assert counts.dtype == np.float64 and np.array_equal(counts, whole)
        assert (counts.sum(axis=1) == n).all()
