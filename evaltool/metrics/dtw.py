"""Dynamic time warping for path fidelity (nDTW, SDTW).

``fastdtw`` (the default) is what VLN-CE's evaluation calls, so nDTW / SDTW compare with published
VLN-CE numbers; ``exact`` is an explicit choice.

``exact``: the DTW of Ilharco et al. (2019), D[i, j] = c[i, j] + min(D[i-1, j], D[i, j-1], D[i-1, j-1]),
computed without a per-cell Python loop: the cells of one anti-diagonal (i + j = k) depend only on the
two diagonals before it, so each diagonal is a few vector operations over all its cells, and many
episodes are swept at once as a padded batch. Every cell is the textbook recurrence's own expression
(one addition after exact minima), so the values are those of the plain O(n*m) loop given the same
point costs.

``fastdtw``: the approximation of Salvador & Chan as implemented by the ``fastdtw`` package (radius 1),
which VLN-CE uses by default; re-implemented step for step in :mod:`evaltool.metrics.fastdtw` (coarsening
by pairwise means, window expansion, the same tie-breaking), on the same diagonal sweep, so its numbers
match VLN-CE's, including where it exceeds exact DTW.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: the DTW variants, the default first
DTW_MODES = ("fastdtw", "exact")
#: VLN-CE's NDTW measure calls ``fastdtw.fastdtw(locations, gt_locations, dist=euclidean)``
DEFAULT_DTW = "fastdtw"
_BATCH = 256
_N_BIN = 16


def pairwise_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) Euclidean distances between the rows of ``a`` (N, D) and ``b`` (M, D)."""
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))


def _diagonal_rows(k: int, N: int, M: int) -> tuple[int, int]:
    """The rows ``lo..hi`` of anti-diagonal ``k`` of an (N, M) table (its cells are (i, k - i))."""
    return max(0, k - M + 1), min(k, N - 1)


def _step(k: int, lo: int, hi: int, c: np.ndarray, prev1: np.ndarray, prev2: np.ndarray, cur: np.ndarray,
          best: np.ndarray) -> None:
    """Diagonal ``k`` of D from its costs ``c`` (rows lo..hi, first axis) and the two diagonals before.

    The diagonals are stored by row in slots ``i + 1``; slot 0 is the i = -1 border and stays inf, and
    a slot outside a diagonal's rows is never read by the next two, so no slot needs resetting.
    """
    if k == 0:
        cur[1] = c[0]  # D[0, 0] = c[0, 0]
        return
    b = best[: hi - lo + 1]
    np.minimum(prev1[lo : hi + 1], prev1[lo + 1 : hi + 2], out=b)  # D[i-1, j], D[i, j-1]
    np.minimum(b, prev2[lo : hi + 1], out=b)  # D[i-1, j-1]
    np.add(c, b, out=cur[lo + 1 : hi + 2])


def dtw_from_cost(cost: np.ndarray) -> float:
    """Exact DTW of a precomputed (N, M) point-cost matrix (any distance, e.g. graph shortest paths)."""
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or 0 in c.shape:
        raise ValueError(f"cost matrix must be 2-D and non-empty, got shape {c.shape}")
    N, M = c.shape
    flipped = c[:, ::-1]  # anti-diagonal k of c is diagonal M-1-k of the flipped matrix, rows ascending
    prev2, prev1, cur = (np.full(N + 1, np.inf) for _ in range(3))
    best = np.empty(N)
    for k in range(N + M - 1):
        lo, hi = _diagonal_rows(k, N, M)
        _step(k, lo, hi, np.diagonal(flipped, offset=M - 1 - k), prev1, prev2, cur, best)
        prev2, prev1, cur = prev1, cur, prev2
    return float(prev1[N])


_PAD = 1.0e6  # coordinate of padding points: far from everything, finite


def _pass_batch(P: np.ndarray, R: np.ndarray, n: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact DTW of the Euclidean costs between padded paths ``P`` (3, N, B) and references ``R``
    (3, M, B), episode b using ``P[:, :n[b], b]`` and ``R[:, :m[b], b]``, and the per-reference-point
    distance to the nearest path point (B, M), in one sweep over the anti-diagonals.

    A diagonal's costs are computed as it is swept, ``sqrt((dx^2 + dy^2) + dz^2)``, with the
    references reversed once so that its cells (i, k - i) are two ascending slices. Padding never
    reaches a result: D[n-1, m-1] depends only on cells (i < n, j < m), and a padded path point is
    far from every reference point, so it is never the nearest one.
    """
    _, N, B = P.shape
    M = R.shape[1]
    rev = np.ascontiguousarray(R[:, ::-1])  # slot M-1-j holds reference point j
    nearest = np.full((M, B), np.inf)  # by slot, like rev
    prev2, prev1, cur = (np.full((N + 1, B), np.inf) for _ in range(3))
    diff = np.empty((3, N, B))
    cost = np.empty((N, B))
    best = np.empty((N, B))
    out = np.empty(B)
    # the episodes whose last cell (n-1, m-1) lies on each diagonal
    last = n + m - 2
    order = np.argsort(last, kind="stable")
    ending = {int(last[g[0]]): g for g in np.split(order, np.flatnonzero(np.diff(last[order])) + 1) if g.size}
    for k in range(N + M - 1):
        lo, hi = _diagonal_rows(k, N, M)
        length = hi - lo + 1
        slots = slice(M - 1 - k + lo, M - k + hi)  # j = k-lo down to k-hi, ascending slots
        d = diff[:, :length]
        np.subtract(P[:, lo : hi + 1], rev[:, slots], out=d)
        np.square(d, out=d)
        c = cost[:length]
        np.add(d[0], d[1], out=c)
        c += d[2]
        np.sqrt(c, out=c)
        near = nearest[slots]
        np.minimum(near, c, out=near)
        _step(k, lo, hi, c, prev1, prev2, cur, best)
        done = ending.get(k)
        if done is not None:
            out[done] = cur[n[done], done]
        prev2, prev1, cur = prev1, cur, prev2
    return out, nearest[::-1].T


def _batches(n_all: np.ndarray, m_all: np.ndarray, size: int = _BATCH, n_bin: int = _N_BIN) -> list[np.ndarray]:
    """Index groups of similar path and reference lengths (little padding)."""
    groups = []
    bins = n_all // n_bin
    for b in np.unique(bins):
        idx = np.flatnonzero(bins == b)
        idx = idx[np.argsort(m_all[idx], kind="stable")]
        groups.extend(idx[k : k + size] for k in range(0, len(idx), size))
    return groups


def padded_batch(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray], idx: np.ndarray, n_all: np.ndarray,
                 m_all: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``idx`` as padded arrays: paths (3, N, B) padded with +_PAD, references (3, M, B) with
    -_PAD, so that a padding point is far from every real point and from the other side's padding."""
    n, m = n_all[idx], m_all[idx]
    N, M, B = int(n.max()), int(m.max()), len(idx)
    P = np.full((3, N, B), _PAD)
    R = np.full((3, M, B), -_PAD)
    for col, j in enumerate(idx):
        P[:, : n[col], col] = paths[j].T
        R[:, : m[col], col] = refs[j].T
    return P, R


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
        P, R = padded_batch(paths, refs, idx, n_all, m_all)
        dtw[idx], nearest = _pass_batch(P, R, n, m)
        for col, j in enumerate(idx):
            coverage[j] = nearest[col, : m[col]]
    return dtw, coverage


def dtw_exact_many(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray]) -> np.ndarray:
    """Exact DTW with Euclidean point cost for many (path, reference) pairs at once."""
    return path_reference_pass(paths, refs)[0]


def dtw_many(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray], mode: str = DEFAULT_DTW) -> np.ndarray:
    """DTW of each (path, reference) pair, ``mode`` in :data:`DTW_MODES`."""
    if mode == "exact":
        return dtw_exact_many(paths, refs)
    if mode == "fastdtw":
        from evaltool.metrics.fastdtw import fastdtw_many  # a cycle: fastdtw builds on this module's batches

        return fastdtw_many(paths, refs)
    raise ValueError(f"unknown DTW mode {mode!r}; valid: {', '.join(DTW_MODES)}")


def normalized_dtw(dtw: np.ndarray | float, ref_len: np.ndarray | int, threshold: float = 3.0):
    """nDTW = exp(-DTW / (|R| * threshold))."""
    return np.exp(-np.asarray(dtw, dtype=float) / (np.asarray(ref_len, dtype=float) * threshold))
