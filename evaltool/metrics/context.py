"""What metrics read: aligned episodes and trajectories, distances to goal, SPL's d0, the DTW mode."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.trajectory import Trajectory
from evaltool.errors import DataError, MetricError
from evaltool.metrics.distance import DistanceProvider
from evaltool.metrics.dtw import DEFAULT_DTW, path_reference_pass
from evaltool.metrics.registry import METRICS, scorer_metrics

#: the d0 source of an episode whose file gives its geodesic start-to-goal distance (R2R-CE, RxR-CE and
#: our generated benchmarks carry ``info.geodesic_distance``; habitat-lab's SPL takes d0 from it)
D0_FROM_EPISODE = "info.geodesic_distance"


def episode_geodesic_distance(episode: Episode) -> float:
    """The episode's ``info.geodesic_distance`` (m), NaN where the episode has none."""
    value = episode.info.get("geodesic_distance")
    if value is None:
        return float("nan")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
        raise DataError(f"info.geodesic_distance: expected a finite number >= 0 (m), found {value!r}",
                        record=f"episode {episode.episode_id}")
    return float(value)


def mixed_label(sources: list[str], default: str) -> str:
    """One label for per-episode sources: the source when all agree, else the sources joined by ``+``
    (the episode file's and logged distances first); ``default`` when there are none."""
    if not sources:
        return default
    return "+".join(sorted(set(sources), key=lambda s: (s not in (D0_FROM_EPISODE, "logged"), s)))


class MetricContext:
    """Episodes and their trajectories (same order), plus memoized per-episode quantities.

    Args:
        episodes: the episodes scored.
        trajectories: one per episode, same order.
        distance: the provider of distance to goal (simulator-logged distances take precedence).
        dtw: ``"fastdtw"`` (VLN-CE's, the default) or ``"exact"``.
        success_distance: the success threshold (m); VLN-CE uses 3.0, strict ``<``.
    """

    def __init__(
        self,
        episodes: list[Episode],
        trajectories: list[Trajectory],
        distance: DistanceProvider,
        dtw: str = DEFAULT_DTW,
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
        self._in_progress: list[str] = []  # the metrics being computed, innermost last

    def __len__(self) -> int:
        return len(self.episodes)

    def value(self, name: str) -> np.ndarray:
        """Per-episode values of metric ``name`` (computed once). A metric reads only the metrics its
        ``needs`` declare, and each of them must be registered (checked before it is computed)."""
        if self._in_progress and name not in METRICS.get(self._in_progress[-1]).needs:
            raise MetricError(f"metric {self._in_progress[-1]!r} reads {name!r} without declaring it in its needs")
        if name not in self._values:
            if name in self._in_progress:
                raise MetricError(f"metric {name!r} depends on itself")
            spec = METRICS.get(name)
            if spec.from_rows:
                raise MetricError(f"metric {name!r} is read from a run's per-episode rows (evaltool ablate), not computed "
                                  f"from trajectories; computed ones: {', '.join(scorer_metrics())}")
            lacking = [n for n in spec.needs if n not in METRICS]
            if lacking:
                raise MetricError(f"metric {name!r} needs {', '.join(map(repr, lacking))}, not a registered metric "
                                  f"(registered: {', '.join(METRICS.names())})")
            self._in_progress.append(name)
            try:
                self._values[name] = np.asarray(spec.fn(self), dtype=float)
            finally:
                self._in_progress.pop()
        return self._values[name]

    @cached_property
    def logged_distance_mask(self) -> np.ndarray:
        """Which episodes carry simulator-logged distances to goal (they take precedence)."""
        return np.array([t.distance_to_goal is not None for t in self.trajectories], dtype=bool)

    @cached_property
    def distances_to_goal(self) -> list[np.ndarray]:
        """Per episode, the distance to goal (m) of every recorded position, start included."""
        out = [None if t.distance_to_goal is None else np.asarray(t.distance_to_goal, dtype=float) for t in self.trajectories]
        todo = [i for i, d in enumerate(out) if d is None]
        if todo:
            computed = self.distance.to_goal_many([self.episodes[i] for i in todo], [self.trajectories[i].positions for i in todo])
            for i, d in zip(todo, computed, strict=True):
                out[i] = np.asarray(d, dtype=float)
        return out

    @cached_property
    def unique_paths(self) -> list[np.ndarray]:
        """Positions with consecutive duplicates removed (nDTW's P)."""
        if not self.trajectories:
            return []
        counts = np.array([len(t.positions) for t in self.trajectories])
        pts = np.concatenate([t.positions for t in self.trajectories])
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        starts = np.cumsum(counts) - counts
        keep[starts] = True  # each trajectory's first position always stays
        kept = np.add.reduceat(keep, starts)
        return np.split(pts[keep], np.cumsum(kept)[:-1])

    @cached_property
    def path_reference(self) -> tuple[np.ndarray, list[np.ndarray | None]]:
        """One pass over the (path, gt locations) cost matrices: exact DTW per episode (NaN without
        gt) and, per episode, each gt location's distance to its nearest path point (CLS coverage)."""
        idx = np.flatnonzero(self.has_gt)
        dtw = np.full(len(self), np.nan)
        coverage: list[np.ndarray | None] = [None] * len(self)
        if len(idx):
            d, cov = path_reference_pass([self.unique_paths[i] for i in idx], [self.episodes[i].gt_locations for i in idx])
            dtw[idx] = d
            for k, i in enumerate(idx):
                coverage[i] = cov[k]
        return dtw, coverage

    @cached_property
    def has_gt(self) -> np.ndarray:
        return np.array([e.gt_locations is not None and len(e.gt_locations) > 0 for e in self.episodes], dtype=bool)

    @cached_property
    def distance_sources(self) -> list[str]:
        """Per episode, where its distances to goal come from: ``logged`` or the provider's spec."""
        return ["logged" if m else self.distance.spec for m in self.logged_distance_mask]

    def distance_label(self) -> str:
        """What distances were used: the provider, ``logged``, or both (``logged+<provider>``)."""
        return mixed_label(self.distance_sources, self.distance.spec)

    @cached_property
    def episode_d0(self) -> np.ndarray:
        """Per episode, the episode file's geodesic start-to-goal distance (NaN where it has none)."""
        return np.array([episode_geodesic_distance(e) for e in self.episodes], dtype=float)

    @cached_property
    def d0_sources(self) -> list[str]:
        """Per episode, where SPL's d0 comes from: :data:`D0_FROM_EPISODE` or the distance source."""
        return [D0_FROM_EPISODE if np.isfinite(g) else src for g, src in zip(self.episode_d0, self.distance_sources, strict=True)]

    def d0_label(self) -> str:
        """Where SPL's d0 came from, over all episodes (``info.geodesic_distance+euclidean`` when mixed)."""
        return mixed_label(self.d0_sources, D0_FROM_EPISODE)

    @cached_property
    def start_distances(self) -> np.ndarray:
        """SPL's d0 per episode: the episode file's ``info.geodesic_distance`` where it has one (as
        habitat-lab / VLN-CE), else the distance source's d(p_0, g)."""
        d0 = self.episode_d0.copy()
        missing = np.flatnonzero(np.isnan(d0))
        if len(missing):
            d0[missing] = [self.distances_to_goal[i][0] for i in missing]
        return d0
