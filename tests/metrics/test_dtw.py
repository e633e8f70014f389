import math

import numpy as np
import pytest
from scipy.sparse import lil_matrix
from scipy.sparse.csgraph import shortest_path

from evaltool.metrics.dtw import dtw_exact_many, dtw_from_cost, dtw_many, normalized_dtw
from evaltool.metrics.fastdtw import fastdtw, fastdtw_many
from evaltool.metrics.fidelity import coverage_weighted_length_score
from tests.metrics.fastdtw_reference import reference_fastdtw


def naive_dtw(P, R):
    n, m = len(P), len(R)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = float(np.linalg.norm(P[i - 1] - R[j - 1]))
            D[i, j] = c + min(D[i - 1, j], D[i, j - 1], D[i - 1, j - 1])
    return D[n, m]


def grid_graph_distances(rows: int, cols: int) -> dict[tuple[int, int], dict[tuple[int, int], float]]:
    """Shortest-path distances on a unit 4-connected grid graph of rows x cols nodes (x in cols, y in rows)."""
    nodes = [(x, y) for y in range(rows) for x in range(cols)]
    index = {n: i for i, n in enumerate(nodes)}
    adj = lil_matrix((len(nodes), len(nodes)))
    for (x, y), i in index.items():
        for nb in ((x + 1, y), (x, y + 1)):
            if nb in index:
                adj[i, index[nb]] = 1.0
    sp = shortest_path(adj.tocsr(), directed=False)
    return {a: {b: sp[index[a], index[b]] for b in nodes} for a in nodes}


def test_r4r_reference_vector_on_grid_graph():
    # R4R (Ilharco et al. 2019) reference: 3x4 unit grid graph, graph shortest-path point cost
    d = grid_graph_distances(rows=3, cols=4)
    P = [(0, 0), (1, 0), (2, 0), (3, 0)]
    R = [(0, 0), (1, 0), (2, 1), (3, 2)]
    cost = np.array([[d[p][r] for r in R] for p in P])
    dtw = dtw_from_cost(cost)
    assert dtw == pytest.approx(3.0, abs=1e-12)
    assert normalized_dtw(dtw, len(R), 3.0) == pytest.approx(0.77880078307140488, rel=1e-14)


def test_r4r_five_node_reference_normalisation():
    assert normalized_dtw(1.5461700564297585, 5, 3.0) == pytest.approx(0.9020566069282614, rel=1e-14)


def test_exact_batch_matches_the_textbook_recurrence():
    rng = np.random.default_rng(7)
    paths = [rng.normal(size=(rng.integers(1, 45), 3)).cumsum(axis=0) for _ in range(80)]
    refs = [rng.normal(size=(rng.integers(1, 45), 3)).cumsum(axis=0) for _ in range(80)]
    got = dtw_exact_many(paths, refs)
    expected = np.array([naive_dtw(p, r) for p, r in zip(paths, refs, strict=True)])
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)


def test_identical_paths_have_zero_dtw_and_unit_cls():
    path = np.cumsum(np.random.default_rng(1).normal(size=(30, 3)), axis=0)
    assert dtw_exact_many([path], [path])[0] == pytest.approx(0.0, abs=1e-9)
    assert coverage_weighted_length_score(path, path, 3.0) == pytest.approx(1.0, abs=1e-12)


def test_cls_hand_computed():
    # reference 0 -> 6 m along x; path stops halfway: PC = mean(exp(-d/3)) over r in R
    ref = np.array([[0.0, 0, 0], [3.0, 0, 0], [6.0, 0, 0]])
    path = np.array([[0.0, 0, 0], [3.0, 0, 0]])
    pc = (1 + 1 + math.exp(-1.0)) / 3
    epl = pc * 6.0
    ls = epl / (epl + abs(epl - 3.0))
    assert coverage_weighted_length_score(path, ref, 3.0) == pytest.approx(pc * ls, rel=1e-12)


def _package_fastdtw(x, y):
    fastdtw_pkg = pytest.importorskip("fastdtw")
    # VLN-CE's call: fastdtw(locations, gt_locations, dist=euclidean) with the default radius 1
    return fastdtw_pkg.fastdtw(x, y, dist=lambda a, b: np.linalg.norm(np.array(a) - np.array(b), ord=2))[0]


def test_fastdtw_matches_the_fastdtw_package():
    rng = np.random.default_rng(3)
    for _ in range(40):
        x = rng.normal(size=(rng.integers(1, 60), 3)).cumsum(axis=0)
        y = rng.normal(size=(rng.integers(1, 60), 3)).cumsum(axis=0)
        assert fastdtw(x, y) == pytest.approx(_package_fastdtw(x, y), rel=1e-12, abs=1e-12)


def _pairs(rng, count, max_len, grid=False):
    """Random 3-D walks; on a 0.25 m grid (``grid``) many costs tie, as on real gt locations."""
    out = []
    for _ in range(count):
        a = rng.normal(size=(rng.integers(1, max_len + 1), 3)).cumsum(axis=0)
        b = rng.normal(size=(rng.integers(1, max_len + 1), 3)).cumsum(axis=0)
        if grid:
            a, b = np.round(a * 4) / 4, np.round(b * 4) / 4
        out.append((a, b))
    return out


def test_batched_fastdtw_is_the_plain_one_pair_by_pair():
    rng = np.random.default_rng(5)
    pairs = _pairs(rng, 300, 70) + _pairs(rng, 300, 70, grid=True) + _pairs(rng, 60, 4)
    got = fastdtw_many([a for a, _ in pairs], [b for _, b in pairs])
    expected = np.array([reference_fastdtw(a, b) for a, b in pairs])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    # one pair alone or among others: the same value (no pair's padding reaches another)
    assert fastdtw(*pairs[7]) == pytest.approx(got[7], rel=1e-15)


def test_batched_fastdtw_matches_the_package_with_ties():
    rng = np.random.default_rng(8)
    pairs = _pairs(rng, 80, 50, grid=True) + [(np.zeros((5, 3)), np.zeros((9, 3))), (np.ones((1, 3)), np.ones((3, 3)))]
    got = fastdtw_many([a for a, _ in pairs], [b for _, b in pairs])
    for (a, b), g in zip(pairs, got, strict=True):
        assert g == pytest.approx(_package_fastdtw(a, b), rel=1e-12, abs=1e-12)


def test_fastdtw_can_exceed_exact_dtw():
    rng = np.random.default_rng(11)
    found = None
    for _ in range(200):
        x = rng.normal(size=(12, 3)).cumsum(axis=0)
        y = rng.normal(size=(9, 3)).cumsum(axis=0)
        exact, approx = naive_dtw(x, y), fastdtw(x, y)
        assert approx >= exact - 1e-9  # an upper bound, never below the optimum
        if approx > exact + 1e-6:
            found = (x, y, exact, approx)
            break
    assert found is not None, "no case where fastdtw exceeds exact DTW"
    x, y, exact, approx = found
    assert dtw_many([x], [y], "fastdtw")[0] == pytest.approx(approx)
    assert dtw_many([x], [y], "exact")[0] == pytest.approx(exact)
    assert approx == pytest.approx(_package_fastdtw(x, y), rel=1e-12)


def test_unknown_dtw_mode():
    with pytest.raises(ValueError, match="valid: fastdtw, exact"):
        dtw_many([np.zeros((1, 3))], [np.zeros((1, 3))], "banana")


def _textbook(cost: np.ndarray) -> float:
    n, m = cost.shape
    D = [[math.inf] * (m + 1) for _ in range(n + 1)]
    D[0][0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            D[i][j] = float(cost[i - 1, j - 1]) + min(D[i - 1][j], D[i][j - 1], D[i - 1][j - 1])
    return D[n][m]


def test_the_diagonal_sweep_is_the_textbook_recurrence_bit_for_bit():
    from evaltool.metrics.dtw import path_reference_pass

    rng = np.random.default_rng(11)
    shapes = [(1, 1), (1, 7), (7, 1), (2, 2), (3, 9), (9, 3), (40, 17), (17, 40)]
    for n, m in shapes:
        cost = rng.random((n, m)) * 5
        assert dtw_from_cost(cost) == _textbook(cost)
    paths = [rng.normal(size=(rng.integers(1, 60), 3)).cumsum(axis=0) for _ in range(300)]
    refs = [rng.normal(size=(rng.integers(1, 60), 3)).cumsum(axis=0) for _ in range(300)]
    got, coverage = path_reference_pass(paths, refs)
    for p, r, g, cov in zip(paths, refs, got, coverage, strict=True):
        d = p[:, None, :] - r[None, :, :]
        cost = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2)  # the sweep's own point cost
        assert g == _textbook(cost)
        np.testing.assert_array_equal(cov, cost.min(axis=0))
