import numpy as np
import pytest

from evaltool.metrics.distance import DistanceProvider, EuclideanDistance
from evaltool.scoring import ScoreOptions, score
from tests.factories import make_episode, make_trajectory, straight_line


def per_episode(episodes, trajectories, **opts):
    result = score(episodes, {t.episode_id: t for t in trajectories}, ScoreOptions(n_boot=50, **opts))
    return {r.episode_id: r.metrics for r in result.per_episode}, result


def test_stop_versus_step_limit():
    ep = make_episode("1", goal=(0, 0, -5))
    path = straight_line((0, 0, 0), (0, 0, -4))
    rows, _ = per_episode([ep, make_episode("2", goal=(0, 0, -5))],
                          [make_trajectory("1", path, stop=True), make_trajectory("2", path, stop=False)])
    assert rows["1"]["sr"] == 1.0 and rows["1"]["ne"] == pytest.approx(1.0)
    assert rows["2"]["sr"] == 0.0 and rows["2"]["spl"] == 0.0  # ran out of steps: no STOP, no success
    assert rows["2"]["osr"] == 1.0  # oracle success needs no STOP


def test_stopping_at_exactly_three_metres_fails():
    ep = make_episode("1", start=(0, 0, 0), goal=(3, 0, 0))
    rows, _ = per_episode([ep], [make_trajectory("1", [(0, 0, 0)], stop=True)])
    assert rows["1"]["ne"] == 3.0
    assert rows["1"]["sr"] == 0.0 and rows["1"]["osr"] == 0.0


def test_spl_is_one_when_stopping_early():
    ep = make_episode("1", goal=(0, 0, -5))
    rows, _ = per_episode([ep], [make_trajectory("1", straight_line((0, 0, 0), (0, 0, -2.5)))])
    assert rows["1"]["sr"] == 1.0
    assert rows["1"]["pl"] == pytest.approx(2.5)
    assert rows["1"]["spl"] == pytest.approx(1.0)  # 5 / max(5, 2.5)


def test_detour_spl_and_path_length():
    ep = make_episode("1", goal=(0, 0, -5))
    path = np.vstack([straight_line((0, 0, 0), (3, 0, 0)), straight_line((3, 0, 0), (0, 0, -5))[1:]])
    rows, _ = per_episode([ep], [make_trajectory("1", path)])
    pl = 3.0 + np.sqrt(9 + 25)
    assert rows["1"]["pl"] == pytest.approx(pl)
    assert rows["1"]["spl"] == pytest.approx(5.0 / pl)
    assert rows["1"]["steps"] == len(path) - 1


def test_leaving_the_goal_area():
    ep = make_episode("1", goal=(0, 0, -5))
    path = np.vstack([straight_line((0, 0, 0), (0, 0, -5)), straight_line((0, 0, -5), (0, 0, -9))[1:]])
    rows, _ = per_episode([ep], [make_trajectory("1", path)])
    assert rows["1"]["ne"] == pytest.approx(4.0)
    assert rows["1"]["sr"] == 0.0 and rows["1"]["spl"] == 0.0
    assert rows["1"]["osr"] == 1.0 and rows["1"]["oracle_ne"] == pytest.approx(0.0)


def test_turns_repeat_positions_but_count_as_steps():
    ep = make_episode("1", goal=(0, 0, -1), gt_locations=[(0, 0, 0), (0, 0, -0.5), (0, 0, -1)])
    path = [(0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, -0.5), (0, 0, -0.5), (0, 0, -1)]
    rows, _ = per_episode([ep], [make_trajectory("1", path)])
    assert rows["1"]["steps"] == 5
    assert rows["1"]["ndtw"] == pytest.approx(1.0)  # consecutive duplicates removed before DTW
    assert rows["1"]["pl"] == pytest.approx(1.0)


def test_spl_zero_when_start_is_goal_and_no_motion():
    ep = make_episode("1", start=(0, 0, 0), goal=(0, 0, 0))
    rows, _ = per_episode([ep], [make_trajectory("1", [(0, 0, 0)])])
    assert rows["1"]["sr"] == 1.0 and rows["1"]["spl"] == 0.0


def test_logged_distances_take_precedence():
    ep = make_episode("1", goal=(0, 0, -5))
    path = straight_line((0, 0, 0), (0, 0, -4), step=1.0)
    logged = [7.0, 6.0, 5.0, 4.0, 3.5]  # a geodesic detour the Euclidean provider cannot see
    rows, result = per_episode([ep], [make_trajectory("1", path, distance_to_goal=logged)])
    assert rows["1"]["ne"] == 3.5 and rows["1"]["sr"] == 0.0
    assert rows["1"]["spl"] == 0.0
    assert result.distance == "logged"


class HalfInfinite(DistanceProvider):
    spec = "half-infinite"

    def to_goal(self, episode, points):
        d = EuclideanDistance().to_goal(episode, points)
        return np.full_like(d, np.inf) if episode.episode_id == "2" else d


def test_non_finite_values_are_excluded_and_counted():
    """Habitat semantics: an unreachable end (NE = inf) is excluded from NE's mean (and counted) but is
    a failure for SR / SPL / OSR (inf < 3 m is false), so it stays in their denominators as 0."""
    eps = [make_episode(str(i), goal=(0, 0, -5)) for i in range(3)]
    trajs = [make_trajectory(str(i), straight_line((0, 0, 0), (0, 0, -4))) for i in range(3)]
    result = score(eps, {t.episode_id: t for t in trajs}, ScoreOptions(distance=HalfInfinite(), n_boot=50))
    assert result.excluded["ne"] == 1 and result.excluded["sr"] == 0 and result.excluded["spl"] == 0
    assert result.metrics["ne"] == pytest.approx(1.0)
    assert result.metrics["sr"] == pytest.approx(2 / 3) and result.metrics["osr"] == pytest.approx(2 / 3)
    assert result.per_episode[2].metrics["sr"] == 0.0 and result.per_episode[2].metrics["spl"] == 0.0
    assert result.excluded["pl"] == 0
    assert any("excluded" in n for n in result.notes)


def test_bootstrap_interval_is_seeded_and_brackets_the_mean():
    eps = [make_episode(str(i), goal=(0, 0, -5)) for i in range(40)]
    trajs = [make_trajectory(str(i), straight_line((0, 0, 0), (0, 0, -(1 + i % 7)))) for i in range(40)]
    preds = {t.episode_id: t for t in trajs}
    a = score(eps, preds, ScoreOptions(n_boot=500, seed=3))
    b = score(eps, preds, ScoreOptions(n_boot=500, seed=3))
    assert a.ci95 == b.ci95
    lo, hi = a.ci95["sr"]
    assert lo < a.metrics["sr"] < hi
    assert a.metrics["sr"] == pytest.approx(np.mean([1 if (1 + i % 7) > 2 else 0 for i in range(40)]))


def test_an_episode_without_goal_cannot_be_scored():
    from dataclasses import replace

    from evaltool.errors import DataError

    ep = replace(make_episode("9"), goals=())
    with pytest.raises(DataError, match="episode 9: episode has no goal"):
        score([ep], {"9": make_trajectory("9", [(0, 0, 0)])}, ScoreOptions(n_boot=10))


def test_unique_paths_match_the_per_trajectory_dedup():
    from evaltool.metrics.context import MetricContext

    rng = np.random.default_rng(2)
    trajs, eps = [], []
    for k in range(20):
        pts = np.round(rng.normal(size=(int(rng.integers(1, 9)), 3)), 1)
        pts[1::2] = pts[0::2][: len(pts[1::2])]
        trajs.append(make_trajectory(str(k), pts))
        eps.append(make_episode(str(k)))
    trajs.append(make_trajectory("same-as-previous-end", trajs[-1].positions[-1:]))
    eps.append(make_episode("same-as-previous-end"))
    ctx = MetricContext(eps, trajs, EuclideanDistance())
    for t, u in zip(trajs, ctx.unique_paths, strict=True):
        np.testing.assert_array_equal(u, t.unique_positions())
