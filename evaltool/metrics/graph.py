"""``graph:DIR``: distances on MP3D navigation graphs (``DIR/<scan>.json``).

Graph files: ``{"nodes": {id: [x, y, z]}, "edges": {name: {"nodes": [a, b], ...}}}`` in Habitat
coordinates; edge weights are the Euclidean lengths between their nodes. A point snaps to its nearest
node; the distance is the Euclidean leg to that node, the graph shortest path, and the leg from the
goal's node to the goal; a straight line when both snap to one node. Disconnected nodes give ``inf``
(excluded from aggregates and counted, never averaged in).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaltool.data.episode import Episode
from evaltool.errors import ConfigError, DataError
from evaltool.io.jsonfiles import load_json
from evaltool.metrics.distance import DISTANCES, DistanceProvider
from evaltool.metrics.dtw import pairwise_euclidean


@dataclass(frozen=True)
class NavGraph:
    """A navigation graph: node positions (K, 3) and all-pairs shortest path lengths (K, K)."""

    node_ids: tuple[str, ...]
    positions: np.ndarray
    shortest: np.ndarray

    @classmethod
    def from_file(cls, path: Path) -> NavGraph:
        data = load_json(path)
        try:
            nodes = data["nodes"]
            edges = data["edges"]
        except (TypeError, KeyError):
            raise DataError("not a navigation graph: expected 'nodes' and 'edges'", path=path) from None
        ids = tuple(nodes)
        if not ids:
            raise DataError("navigation graph has no nodes", path=path)
        index = {n: i for i, n in enumerate(ids)}
        pos = np.asarray([nodes[n] for n in ids], dtype=float)
        if pos.shape != (len(ids), 3) or not np.isfinite(pos).all():
            raise DataError("node positions must be finite [x, y, z]", path=path)
        rows, cols = [], []
        for name, e in (edges.items() if isinstance(edges, dict) else enumerate(edges)):
            try:
                a, b = (index[n] for n in e["nodes"])
            except (KeyError, TypeError, ValueError):
                raise DataError(f"edge {name}: unknown or malformed node ids", path=path) from None
            rows.append(a)
            cols.append(b)
        return cls(node_ids=ids, positions=pos, shortest=_all_pairs(pos, np.array(rows, int), np.array(cols, int)))

    def nearest(self, points: np.ndarray) -> np.ndarray:
        return pairwise_euclidean(np.asarray(points, dtype=float).reshape(-1, 3), self.positions).argmin(axis=1)

    def distance(self, points: np.ndarray, target: np.ndarray) -> np.ndarray:
        """(N,) graph distances from ``points`` (N, 3) to ``target`` (3,)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        t = np.asarray(target, dtype=float)
        n_p = self.nearest(pts)
        n_t = int(self.nearest(t[None])[0])
        leg_p = np.linalg.norm(pts - self.positions[n_p], axis=1)
        leg_t = float(np.linalg.norm(t - self.positions[n_t]))
        d = leg_p + self.shortest[n_p, n_t] + leg_t
        same = n_p == n_t
        d[same] = np.linalg.norm(pts[same] - t, axis=1)
        return d


def _all_pairs(pos: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    k = len(pos)
    w = np.linalg.norm(pos[a] - pos[b], axis=1)
    # an edge of zero length would vanish from a sparse matrix; keep it as a tiny positive weight
    w = np.maximum(w, 1e-12)
    graph = coo_matrix((w, (a, b)), shape=(k, k)).tocsr()
    return shortest_path(graph, method="D", directed=False)


@DISTANCES.register("graph")
class GraphDistance(DistanceProvider):
    """Distances on the navigation graph of each episode's scan, ``DIR/<scan>.json``."""

    def __init__(self, argument: str | None):
        if not argument:
            raise ConfigError("distance 'graph' needs a directory: graph:DIR")
        self.root = Path(argument)
        if not self.root.is_dir():
            raise ConfigError(f"graph directory not found: {self.root}")
        self.spec = f"graph:{self.root}"
        self._graphs: dict[str, NavGraph] = {}

    def graph(self, scan: str) -> NavGraph:
        if scan not in self._graphs:
            path = self.root / f"{scan}.json"
            if not path.is_file():
                raise DataError(f"no navigation graph for scan {scan!r}", path=path)
            self._graphs[scan] = NavGraph.from_file(path)
        return self._graphs[scan]

    def to_goal(self, episode: Episode, points: np.ndarray) -> np.ndarray:
        g = self.graph(episode.scan)
        return np.min([g.distance(points, goal) for goal in episode.goal_positions], axis=0)
