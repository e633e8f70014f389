"""What metrics read: aligned episodes and trajectories, distances to goal, the DTW mode."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.trajectory import Trajectory
from evaltool.errors import MetricError
from evaltool.metrics.distance import DistanceProvider
from evaltool.metrics.registry import METRICS


class MetricContext:
    """Episodes and their trajectories (same order), plus memoized per-episode quantities.

    Args:
        episodes: the episodes scored.
        trajectories: one per episode, same order.
        distance: the provider of distance to goal (simulator-logged distances take precedence).
        dtw: ``"exact"`` or ``"fastdtw"``.
        success_distance: the success threshold (m); VLN-CE uses 3.0, strict ``<``.
    """

    def __init__(
        self,
        episodes: list[Episode],
        trajectories: list[Trajectory],
        distance: DistanceProvider,
        dtw: str = "exact",
        success_distance: float = 3.0,
    ):
        if len(episodes) != len(trajectories):
            raise MetricError(f"{len(episodes)} episodes but {len(trajectories)} trajectories")
        self.episodes = episodes
        self.trajectories = trajectories
        self.distance = distance
        self.dtw = dtw
        self.success_distance = float(success_distance)
        self._values: dict[str, np.ndarray] = {}
        self._in_progress: set[str] = set()

    def __len__(self) -> int:
        return len(self.episodes)

    def value(self, name: str) -> np.ndarray:
        """Per-episode values of metric ``name`` (computed once)."""
        if name not in self._values:
            if name in self._in_progress:
                raise MetricError(f"metric {name!r} depends on itself")
            self._in_progress.add(name)
            spec = METRICS.get(name)
            self._values[name] = np.asarray(spec.fn(self), dtype=float)
            self._in_progress.discard(name)
        return self._values[name]

    @cached_property
    def logged_distance_mask(self) -> np.ndarray:
        """Which episodes carry simulator-logged distances to goal (they take precedence)."""
        return np.array([t.distance_to_goal is not None for t in self.trajectories], dtype=bool)

    @cached_property
    def distances_to_goal(self) -> list[np.ndarray]:
        """Per episode, the distance to goal (m) of every recorded position, start included."""
        out = []
        for ep, traj in zip(self.episodes, self.trajectories, strict=True):
            if traj.distance_to_goal is not None:
                out.append(np.asarray(traj.distance_to_goal, dtype=float))
            else:
                out.append(np.asarray(self.distance.to_goal(ep, traj.positions), dtype=float))
        return out

    @cached_property
    def unique_paths(self) -> list[np.ndarray]:
        """Positions with consecutive duplicates removed (nDTW's P)."""
        return [t.unique_positions() for t in self.trajectories]

    @cached_property
    def has_gt(self) -> np.ndarray:
        return np.array([e.gt_locations is not None and len(e.gt_locations) > 0 for e in self.episodes], dtype=bool)

    def distance_label(self) -> str:
        """What distances were used: the provider, ``logged``, or both."""
        mask = self.logged_distance_mask
        if mask.all() and len(mask):
            return "logged"
        if mask.any():
            return f"logged+{self.distance.spec}"
        return self.distance.spec
