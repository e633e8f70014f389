"""Distance providers: how far a point is from an episode's goal.

A provider is selected by a spec string ``name[:argument]`` (``euclidean``, ``graph:DIR``; the mesh
simulator adds ``geodesic:...``). Factories are registered in :data:`DISTANCES` and called with the
argument (or ``None``). Logged simulator distances, where a trajectory carries them, take precedence
over any provider (see :mod:`evaltool.metrics.navigation`).
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import numpy as np

from evaltool.data.episode import Episode
from evaltool.errors import ConfigError
from evaltool.registry import Registry


class DistanceProvider(abc.ABC):
    """Distance (metres) from points to an episode's goal; minimum over the episode's goals."""

    #: the spec string that selected this provider, reported in results
    spec: str = ""

    @abc.abstractmethod
    def to_goal(self, episode: Episode, points: np.ndarray) -> np.ndarray:
        """(N,) distances from ``points`` (N, 3) to the nearest goal of ``episode``."""

    def to_goal_many(self, episodes: list[Episode], points: list[np.ndarray]) -> list[np.ndarray]:
        """:meth:`to_goal` for many episodes (providers may override it with a vectorized pass)."""
        return [self.to_goal(e, p) for e, p in zip(episodes, points, strict=True)]


DistanceFactory = Callable[[str | None], DistanceProvider]
DISTANCES: Registry[DistanceFactory] = Registry("distance provider")


@DISTANCES.register("euclidean")
class EuclideanDistance(DistanceProvider):
    """Straight-line 3-D distance."""

    def __init__(self, argument: str | None = None):
        if argument:
            raise ConfigError(f"distance 'euclidean' takes no argument, got {argument!r}")
        self.spec = "euclidean"

    def to_goal(self, episode: Episode, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        goals = episode.goal_positions
        d = np.linalg.norm(pts[:, None, :] - goals[None, :, :], axis=-1)
        return d.min(axis=1)

    def to_goal_many(self, episodes: list[Episode], points: list[np.ndarray]) -> list[np.ndarray]:
        if not episodes or any(len(e.goals) != 1 for e in episodes):
            return super().to_goal_many(episodes, points)
        counts = [len(p) for p in points]
        pts = np.concatenate(points).reshape(-1, 3)
        goals = np.repeat(np.stack([e.goals[0].position for e in episodes]), counts, axis=0)
        d = np.sqrt(((pts - goals) ** 2).sum(axis=1))
        return np.split(d, np.cumsum(counts)[:-1])


#: providers whose modules are imported only when a spec names them (they need scipy or open3d)
LAZY_PROVIDERS: dict[str, str] = {
    "graph": "evaltool.metrics.graph",
    "geodesic": "evaltool.sim.distance_provider",
}


def check_distance_name(spec: str) -> None:
    """Refuse a spec whose provider name does not exist, listing the valid ones (no provider is built,
    nothing heavy is imported: a cheap check before any file is read)."""
    name = spec.partition(":")[0]
    if name not in DISTANCES and name not in LAZY_PROVIDERS:
        valid = ", ".join(["euclidean", "graph:DIR", "geodesic:SCENES_DIR"] + [n for n in DISTANCES.names() if n not in ("euclidean", *LAZY_PROVIDERS)])
        raise ConfigError(f"unknown distance {spec!r}; valid: {valid}")


def make_distance(spec: str) -> DistanceProvider:
    """Build the provider a spec string names, e.g. ``"euclidean"`` or ``"graph:/data/graphs"``."""
    check_distance_name(spec)
    name, _, argument = spec.partition(":")
    if name not in DISTANCES:
        import importlib

        importlib.import_module(LAZY_PROVIDERS[name])
    factory = DISTANCES.get(name)
    return factory(argument or None)
