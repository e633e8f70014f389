"""FastDTW (Salvador & Chan 2007) as the ``fastdtw`` package (0.3.4) computes it, which VLN-CE's NDTW
measure calls (``fastdtw(locations, gt_locations, dist=euclidean)``, radius 1), for many pairs at once.

The package's recursion, level by level: below ``radius + 2`` points in either series, a full DTW;
else the FastDTW of both series coarsened by pairwise means (an odd last point dropped), its warping
path dilated by ``radius`` cells and each cell mapped to the four finer cells it covers, and a DTW
restricted to that window. Each DTW takes, per cell, the first of (up, left, diagonal) whose
``D + cost`` is smallest, as the package's ``min(..., key=...)`` does, so the paths (and the windows
they make) are the package's, ties included.

Vectorized like the exact DTW of :mod:`evaltool.metrics.dtw`: a padded batch of pairs of similar
lengths is swept one anti-diagonal at a time (its cells depend only on the two diagonals before it),
cells outside a pair's window held at infinity; the choice of every cell is kept so that all the
batch's paths are traced back together. A window of a monotone warping path, dilated and refined, is
one run of columns per row whose first column never decreases, so the package's row-by-row scan of
the window (``__expand_window``) keeps exactly these cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evaltool.metrics.dtw import _batches, _diagonal_rows, padded_batch

_UP, _LEFT, _DIAG = 0, 1, 2


def _sweep(P: np.ndarray, R: np.ndarray, n: np.ndarray, m: np.ndarray, window: np.ndarray | None,
           keep_choices: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """DTW of each padded pair (``P`` (3, N, B), ``R`` (3, M, B), pair b using ``n[b]`` and ``m[b]``
    points) restricted to ``window`` (N, M, B) bool (``None``: every cell); and, if asked, each cell's
    choice (0 up, 1 left, 2 diagonal), diagonal by diagonal: ``choices[i + j, i, b]`` (int8).

    A cell's value is min(up, left, diagonal) + cost, which is the package's smallest ``D + cost``
    (rounding is monotonic); its choice is the first of them whose sum is smallest. Cells outside the
    window get ``+ inf``, read from the flipped window's diagonals (views, no gather)."""
    _, N, B = P.shape
    M = R.shape[1]
    rev = np.ascontiguousarray(R[:, ::-1])  # slot M-1-j holds reference point j
    prev2, prev1, cur = (np.full((N + 1, B), np.inf) for _ in range(3))  # diagonals by row, slot i + 1
    penalty = None if window is None else np.where(window, 0.0, np.inf)[:, ::-1]  # cell (i, j) at (i, M-1-j)
    choices = np.empty((N + M - 1, N, B), dtype=np.int8) if keep_choices else None
    diff = np.empty((3, N, B))
    cost = np.empty((N, B))
    best = np.empty((N, B))
    out = np.empty(B)
    last = n + m - 2
    order = np.argsort(last, kind="stable")  # the pairs whose last cell (n-1, m-1) lies on each diagonal
    ending = {int(last[g[0]]): g for g in np.split(order, np.flatnonzero(np.diff(last[order])) + 1) if g.size}
    for k in range(N + M - 1):
        lo, hi = _diagonal_rows(k, N, M)
        length = hi - lo + 1
        d = diff[:, :length]
        np.subtract(P[:, lo : hi + 1], rev[:, M - 1 - k + lo : M - k + hi], out=d)
        np.square(d, out=d)
        c = cost[:length]
        np.add(d[0], d[1], out=c)
        c += d[2]
        np.sqrt(c, out=c)
        v = cur[lo + 1 : hi + 2]
        if k == 0:
            v[:] = c  # D[0, 0] = 0 + c[0, 0], from the origin diagonally
            if choices is not None:
                choices[0, 0] = _DIAG
        else:
            up, left, diag = prev1[lo : hi + 1], prev1[lo + 1 : hi + 2], prev2[lo : hi + 1]
            m1 = best[:length]
            np.minimum(up, left, out=m1)
            if choices is not None:
                choice = (left + c < up + c).astype(np.int8)  # _LEFT where strictly better than up
                choice[diag + c < m1 + c] = _DIAG
                choices[k, lo : hi + 1] = choice
            np.minimum(m1, diag, out=m1)
            np.add(m1, c, out=v)
        if penalty is not None:
            v += np.diagonal(penalty, offset=M - 1 - k, axis1=0, axis2=1).T
        done = ending.get(k)
        if done is not None:
            out[done] = cur[n[done], done]
        prev2, prev1, cur = prev1, cur, prev2
    return out, choices


def _trace(choices: np.ndarray, n: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The warping path of every pair, from (n-1, m-1) back to (0, 0), as an (N, M, B) bool mask."""
    path = np.zeros((choices.shape[1], choices.shape[0] - choices.shape[1] + 1, choices.shape[2]), dtype=bool)
    i, j = n - 1, m - 1
    b = np.arange(len(n))
    while len(b):
        path[i, j, b] = True
        c = choices[i + j, i, b]
        i = i - (c != _LEFT)
        j = j - (c != _UP)
        alive = (i >= 0) & (j >= 0)  # (0, 0) steps diagonally to the origin
        i, j, b = i[alive], j[alive], b[alive]
    return path


def _expand(path: np.ndarray, N: int, M: int, radius: int) -> np.ndarray:
    """The package's window at the finer level: the coarse path's cells dilated by ``radius`` (a
    square), each mapped to its 2 x 2 finer cells, cut to (N, M)."""
    nc, mc, B = path.shape
    r = radius
    grown = np.zeros((nc + 2 * r, mc + 2 * r, B), dtype=bool)  # coarse cell (i, j) at (i + r, j + r)
    for a in range(2 * r + 1):
        for b in range(2 * r + 1):
            grown[a : a + nc, b : b + mc] |= path
    fine = grown.repeat(2, axis=0).repeat(2, axis=1)  # finer cell (f, g) at (f + 2r, g + 2r)
    window = np.zeros((N, M, B), dtype=bool)
    rows, cols = min(N, fine.shape[0] - 2 * r), min(M, fine.shape[1] - 2 * r)
    window[:rows, :cols] = fine[2 * r : 2 * r + rows, 2 * r : 2 * r + cols]
    return window


def _halve(X: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Pairwise means of consecutive points, (3, L, B) -> (3, max(sizes // 2), B)."""
    half = int((sizes // 2).max())
    return (X[:, 0 : 2 * half : 2] + X[:, 1 : 2 * half : 2]) / 2.0


def _fastdtw_batch(P: np.ndarray, R: np.ndarray, n: np.ndarray, m: np.ndarray, radius: int,
                   want_path: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """FastDTW of each padded pair; with ``want_path`` also the warping paths (the coarser level's input)."""
    N, M = P.shape[1], R.shape[1]
    coarse = np.flatnonzero((n >= radius + 2) & (m >= radius + 2))
    window = None
    if len(coarse):
        nc, mc = n[coarse] // 2, m[coarse] // 2
        _, path = _fastdtw_batch(_halve(P[:, :, coarse], n[coarse]), _halve(R[:, :, coarse], m[coarse]), nc, mc, radius, True)
        window = np.ones((N, M, P.shape[2]), dtype=bool)  # a full DTW where a series is too short
        window[:, :, coarse] = _expand(path, N, M, radius)
    cost, choices = _sweep(P, R, n, m, window, want_path)
    return cost, (None if choices is None else _trace(choices, n, m))


def fastdtw_many(paths: Sequence[np.ndarray], refs: Sequence[np.ndarray], radius: int = 1) -> np.ndarray:
    """FastDTW with Euclidean point cost of many (path, reference) pairs, as
    ``fastdtw.fastdtw(path, ref, radius, dist=euclidean)[0]`` for each."""
    k = len(paths)
    out = np.full(k, np.nan)
    if k == 0:
        return out
    n_all = np.array([len(p) for p in paths])
    m_all = np.array([len(r) for r in refs])
    for idx in _batches(n_all, m_all):
        P, R = padded_batch(paths, refs, idx, n_all, m_all)
        out[idx] = _fastdtw_batch(P, R, n_all[idx], m_all[idx], radius, False)[0]
    return out


def fastdtw(x: np.ndarray, y: np.ndarray, radius: int = 1) -> float:
    """FastDTW distance with Euclidean point cost, as ``fastdtw.fastdtw(x, y, radius, dist=euclidean)[0]``."""
    return float(fastdtw_many([np.asarray(x, dtype=float)], [np.asarray(y, dtype=float)], radius)[0])
