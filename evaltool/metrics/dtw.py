"""Dynamic time warping for path fidelity (nDTW, SDTW).

``exact``: the DTW of Ilharco et al. (2019), D[i, j] = c[i, j] + min(D[i-1, j], D[i, j-1], D[i-1, j-1]),
computed without a per-cell Python loop: along a row, ``D[i, j] = min(a[j], D[i, j-1]) + c[i, j]`` with
``a[j] = min(D[i-1, j], D[i-1, j-1])`` is a min-plus prefix scan, ``D[i, j] = S[j] + cummin_k(a[k] - S[k-1])``
with ``S`` the running sum of the row's costs, and many episodes are scanned at once as a padded batch.

``fastdtw``: the approximation of Salvador & Chan as implemented by the ``fastdtw`` package (radius 1),
which VLN-CE uses by default; re-implemented step for step (coarsening by pairwise means, window
expansion, the same tie-breaking) so its numbers match VLN-CE's, including where it exceeds exact DTW.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DTW_MODES = ("exact", "fastdtw")
_BATCH = 128


def pairwise_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) Euclidean distances between the rows of ``a`` (N, D) and ``b`` (M, D)."""
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))


def dtw_from_cost(cost: np.ndarray) -> float:
    """Exact DTW of a precomputed (N, M) point-cost matrix (any distance, e.g. graph shortest paths)."""
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or 0 in c.shape:
        raise ValueError(f"cost matrix must be 2-D and non-empty, got shape {c.shape}")
    return float(_scan_batch(c[:, None, :], np.array([c.shape[0]]), np.array([c.shape[1]]))[0])


_PAD = 1.0e6  # coordinate of padding points: far from everything, finite (no inf - inf in the scan)


def _scan_batch(cost: np.ndarray, n: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Exact DTW for a padded batch ``cost`` laid out (N, B, M): episode b uses ``cost[:n[b], b, :m[b]]``."""
    N, B, M = cost.shape
    out = np.empty(B)
    rows = np.arange(B)
    # S[i, j], running sums along every row of every episode at once; a loop of M vector additions
    # is several times faster than np.cumsum along the short last axis
    prefix = np.empty_like(cost)
    prefix[:, :, 0] = cost[:, :, 0]
    for j in range(1, M):
        np.add(prefix[:, :, j - 1], cost[:, :, j], out=prefix[:, :, j])
    shifted = prefix - cost  # S[i, j-1]
    t = np.empty((B, M))
    d = np.empty((B, M))
    a = np.full((B, M), np.inf)
    a[:, 0] = 0.0
    for i in range(N):
        np.subtract(a, shifted[i], out=t)
        np.minimum.accumulate(t, axis=1, out=t)
        np.add(t, prefix[i], out=d)
        done = n == i + 1
        if done.any():
            out[done] = d[rows[done], m[done] - 1]
        a[:, 0] = d[:, 0]
        np.minimum(d[:, 1:], d[:, :-1], out=a[:, 1:])
    return np.maximum(out, 0.0)


def _pass_batch(P: np.ndarray, R: np.ndarray, n: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_scan_batch` of the Euclidean costs between padded paths ``P`` (3, N, B, 1) and references
    ``R`` (3, 1, B, M), one row of costs at a time, and the per-reference-point minimum over the path.

    Row by row, every array is (B, M) and stays in cache, instead of six (N, B, M) arrays passing
    through memory; each value is computed by the same operations in the same order as building the
    whole cost matrix first (running sums along a row are sequential either way, minima are exact),
    so the results are identical.
    """
    N, B, M = P.shape[1], P.shape[2], R.shape[3]
    out = np.empty(B)
    rows = np.arange(B)
    cost = np.empty((B, M))
    diff = np.empty((B, M))
    prefix = np.empty((B, M))
    t = np.empty((B, M))
    d = np.empty((B, M))
    nearest = np.full((B, M), np.inf)
    a = np.full((B, M), np.inf)
    a[:, 0] = 0.0
    for i in range(N):
        np.subtract(P[0, i], R[0, 0], out=cost)
        np.square(cost, out=cost)
        for axis in (1, 2):
            np.subtract(P[axis, i], R[axis, 0], out=diff)
            np.square(diff, out=diff)
            cost += diff
        np.sqrt(cost, out=cost)
        np.minimum(nearest, cost, out=nearest)
        np.add.accumulate(cost, axis=1, out=prefix)  # S[i, j]
        np.subtract(prefix, cost, out=diff)  # S[i, j-1]
        np.subtract(a, diff, out=t)
        np.minimum.accumulate(t, axis=1, out=t)
        np.add(t, prefix, out=d)
        done = n == i + 1
        if done.any():
            out[done] = d[rows[done], m[done] - 1]
        a[:, 0] = d[:, 0]
        np.minimum(d[:, 1:], d[:, :-1], out=a[:, 1:])
    return np.maximum(out, 0.0), nearest


def _batches(n_all: np.ndarray, m_all: np.ndarray, size: int = _BATCH, n_bin: int = 8) -> list[np.ndarray]:
    """Index groups of similar path and reference lengths (little padding)."""
    groups = []
    bins = n_all // n_bin
    for b in np.unique(bins):
        idx = np.flatnonzero(bins == b)
        idx = idx[np.argsort(m_all[idx], kind="stable")]
        groups.extend(idx[k : k + size] for k in range(0, len(idx), size))
    return groups


def path_reference_pass(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """One pass over the Euclidean cost matrices of many (path, reference) pairs.

    Returns the exact DTW of each pair and, per pair, the distance from each reference point to its
    nearest path point (the coverage term of CLS).
    """
    k = len(paths)
    dtw = np.full(k, np.nan)
    coverage: list[np.ndarray] = [np.empty(0)] * k
    if k == 0:
        return dtw, coverage
    n_all = np.array([len(p) for p in paths])
    m_all = np.array([len(r) for r in refs])
    for idx in _batches(n_all, m_all):
        n, m = n_all[idx], m_all[idx]
        N, M, B = int(n.max()), int(m.max()), len(idx)
        P = np.full((3, N, B, 1), _PAD)
        R = np.full((3, 1, B, M), -_PAD)
        for col, j in enumerate(idx):
            P[:, : n[col], col, 0] = paths[j].T
            R[:, 0, col, : m[col]] = refs[j].T
        dtw[idx], nearest = _pass_batch(P, R, n, m)
        for col, j in enumerate(idx):
            coverage[j] = nearest[col, : m[col]]
    return dtw, coverage


def dtw_exact_many(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray]) -> np.ndarray:
    """Exact DTW with Euclidean point cost for many (path, reference) pairs at once."""
    return path_reference_pass(paths, refs)[0]


# --- fastdtw (radius r), as the fastdtw package computes it ----------------------------------------


def _reduce_by_half(x: np.ndarray) -> np.ndarray:
    n = len(x) - len(x) % 2
    return (x[0:n:2] + x[1:n:2]) / 2.0


def _expand_window(path: list[tuple[int, int]], len_x: int, len_y: int, radius: int) -> list[tuple[int, int]]:
    path_ = set(path)
    for i, j in path:
        for a in range(-radius, radius + 1):
            for b in range(-radius, radius + 1):
                path_.add((i + a, j + b))
    window_ = set()
    for i, j in path_:
        window_.update(((2 * i, 2 * j), (2 * i, 2 * j + 1), (2 * i + 1, 2 * j), (2 * i + 1, 2 * j + 1)))
    window = []
    start_j = 0
    for i in range(len_x):
        new_start_j = None
        for j in range(start_j, len_y):
            if (i, j) in window_:
                window.append((i, j))
                if new_start_j is None:
                    new_start_j = j
            elif new_start_j is not None:
                break
        start_j = new_start_j
    return window


def _windowed_dtw(x: np.ndarray, y: np.ndarray, window) -> tuple[float, list[tuple[int, int]]]:
    len_x, len_y = len(x), len(y)
    cost = pairwise_euclidean(x, y).tolist()
    if window is None:
        window = [(i, j) for i in range(len_x) for j in range(len_y)]
    inf = (float("inf"), -1, -1)
    D: dict[tuple[int, int], tuple[float, int, int]] = {(0, 0): (0.0, 0, 0)}
    get = D.get
    for i0, j0 in window:
        i, j = i0 + 1, j0 + 1
        dt = cost[i0][j0]
        up, left, diag = get((i - 1, j), inf), get((i, j - 1), inf), get((i - 1, j - 1), inf)
        # min() over (up, left, diag) keyed on the cost keeps the first minimum: same tie-breaking
        best = (up[0] + dt, i - 1, j)
        if left[0] + dt < best[0]:
            best = (left[0] + dt, i, j - 1)
        if diag[0] + dt < best[0]:
            best = (diag[0] + dt, i - 1, j - 1)
        D[i, j] = best
    path = []
    i, j = len_x, len_y
    while not (i == j == 0):
        path.append((i - 1, j - 1))
        _, i, j = D[i, j]
    path.reverse()
    return D[len_x, len_y][0], path


def _fastdtw(x: np.ndarray, y: np.ndarray, radius: int) -> tuple[float, list[tuple[int, int]]]:
    min_size = radius + 2
    if len(x) < min_size or len(y) < min_size:
        return _windowed_dtw(x, y, None)
    _, path = _fastdtw(_reduce_by_half(x), _reduce_by_half(y), radius)
    window = _expand_window(path, len(x), len(y), radius)
    return _windowed_dtw(x, y, window)


def fastdtw(x: np.ndarray, y: np.ndarray, radius: int = 1) -> float:
    """FastDTW distance with Euclidean point cost, as ``fastdtw.fastdtw(x, y, radius, dist=euclidean)``."""
    return float(_fastdtw(np.asarray(x, dtype=float), np.asarray(y, dtype=float), radius)[0])


def dtw_many(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray], mode: str = "exact") -> np.ndarray:
    """DTW of each (path, reference) pair, ``mode`` in :data:`DTW_MODES`."""
    if mode == "exact":
        return dtw_exact_many(paths, refs)
    if mode == "fastdtw":
        return np.array([fastdtw(p, r) for p, r in zip(paths, refs, strict=True)], dtype=float)
    raise ValueError(f"unknown DTW mode {mode!r}; valid: {', '.join(DTW_MODES)}")


def normalized_dtw(dtw: np.ndarray | float, ref_len: np.ndarray | int, threshold: float = 3.0):
    """nDTW = exp(-DTW / (|R| * threshold))."""
    return np.exp(-np.asarray(dtw, dtype=float) / (np.asarray(ref_len, dtype=float) * threshold))
