"""The ``geodesic:DIR`` distance provider: geodesic distance on the navigable map of each episode's
scene mesh, found under the scenes root ``DIR`` (:mod:`evaltool.scenes.resolve`).

Per scene (and floor) the navigable map of every component is built once; per episode the
component of its start is used, and per goal its distance field (both cached). The agent body is
R2R-CE's (radius 0.1 m, height 1.5 m) unless a :class:`NavigableConfig` is given. Registered in
:data:`evaltool.metrics.distance.DISTANCES` when this module is imported (``import evaltool.sim``
imports it; ``make_distance("geodesic:DIR")`` imports it lazily).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evaltool.data.episode import Episode
from evaltool.errors import ConfigError, SimulationError
from evaltool.metrics.distance import DISTANCES, DistanceProvider
from evaltool.scenes.resolve import open_scene
from evaltool.sim.geodesic import distances_to_goal
from evaltool.sim.navigable import NavigableConfig, NavigableMap, compute_navigable_map, floor_of


@DISTANCES.register("geodesic")
class GeodesicDistance(DistanceProvider):
    """Geodesic distance (m) to the nearest goal on the scene's navigable grid."""

    def __init__(self, argument: str | None = None, *, config: NavigableConfig | None = None):
        if not argument:
            raise ConfigError("distance 'geodesic' needs a scenes root: geodesic:DIR")
        self.root = Path(argument)
        if not self.root.is_dir():
            raise ConfigError("distance 'geodesic': scenes root is not a directory", path=self.root)
        self.spec = f"geodesic:{argument}"
        self.config = config or NavigableConfig()
        self._scenes: dict = {}
        self._maps: dict = {}

    def _scene(self, scene_id: str):
        if scene_id not in self._scenes:
            self._scenes[scene_id] = open_scene(scene_id, self.root)
        return self._scenes[scene_id]

    def navmap(self, episode: Episode) -> NavigableMap:
        """The navigable map of the component of the episode's start (cached)."""
        scene = self._scene(episode.scene_id)
        start = np.asarray(episode.start_position, dtype=float)
        key = (episode.scene_id, floor_of(scene, start, self.config))
        if key not in self._maps:
            self._maps[key] = compute_navigable_map(scene, start=start, connected=False, config=self.config)
        try:
            return self._maps[key].component_map(start)
        except SimulationError as exc:
            raise SimulationError(
                f"scene {episode.scene_id}: start {exc.message.removeprefix('point ')}", path=scene.source,
                record=episode.episode_id,
            ) from exc

    def to_goal(self, episode: Episode, points: np.ndarray) -> np.ndarray:
        navmap = self.navmap(episode)
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.min(np.stack([distances_to_goal(navmap, pts, g) for g in episode.goal_positions]), axis=0)
