"""A plain, one-pair-at-a-time FastDTW written from the ``fastdtw`` package's pure-Python source (0.3.4):
the reference the vectorized :mod:`evaltool.metrics.fastdtw` is checked against, package or not."""

import numpy as np


def pairwise_euclidean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))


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


def reference_fastdtw(x: np.ndarray, y: np.ndarray, radius: int = 1) -> float:
    """FastDTW distance with Euclidean point cost, as ``fastdtw.fastdtw(x, y, radius, dist=euclidean)``."""
    return float(_fastdtw(np.asarray(x, dtype=float), np.asarray(y, dtype=float), radius)[0])


