"""Landmark memory M_S (the paper's loop, step 4): masks back-projected with K and T_map<-camera
(:func:`evaltool.geometry.projection.backproject`), outliers rejected (depth range, then a median /
MAD distance filter, one vectorized pass), the cluster centre taken, and entries matched by label
and distance."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from evaltool.errors import ConfigError, PerceptionError
from evaltool.geometry.projection import backproject_mask

CENTRE_ESTIMATORS = ("bbox", "median", "mean")


@dataclass(frozen=True)
class MemoryConfig:
    """Attributes:
    match_radius: a cluster updates the nearest same-label entry whose centre is within this (m);
        farther, it creates a new entry (same-label instances stay separate).
    min_points: fewest back-projected inlier points a mask needs to update the memory (count).
    max_range: points farther than this from the camera are dropped before clustering (m).
    outlier_mad: points whose distance to the median point exceeds median + outlier_mad * MAD of
        those distances are rejected (unitless; MAD scaled by 1.4826 to a standard deviation).
    centre: cluster centre estimator: ``bbox`` (midpoint of the inliers' trimmed axis-aligned box:
        the box centre when two faces are seen), ``median`` or ``mean`` of the inliers.
    bbox_trim: percent of points trimmed at each end of each axis for ``bbox`` (%).
    reliable_count: observations an entry needs to be reliable (count).
    reliable_spread: largest RMS distance of an entry's observed centres from its centre for it to be
        reliable (m).
    """

    match_radius: float = 1.0
    min_points: int = 20
    max_range: float = 8.0
    outlier_mad: float = 3.0
    centre: str = "bbox"
    bbox_trim: float = 1.0
    reliable_count: int = 2
    reliable_spread: float = 0.25

    def __post_init__(self):
        for name in ("match_radius", "max_range", "outlier_mad", "reliable_spread"):
            v = getattr(self, name)
            if not v > 0:
                raise ConfigError(f"memory.{name} = {v!r}: expected > 0")
        for name in ("min_points", "reliable_count"):
            if getattr(self, name) < 1:
                raise ConfigError(f"memory.{name} = {getattr(self, name)!r}: expected a count >= 1")
        if self.centre not in CENTRE_ESTIMATORS:
            raise ConfigError(f"memory.centre = {self.centre!r}: expected one of {', '.join(CENTRE_ESTIMATORS)}")
        if not 0 <= self.bbox_trim < 50:
            raise ConfigError(f"memory.bbox_trim = {self.bbox_trim!r}: expected a percent in [0, 50)")


@dataclass(frozen=True)
class LandmarkEntry:
    """One landmark of M_S, as a decision or a log sees it.

    Attributes:
        id: entry id (unique in the episode, never reused).
        label: the query label it was grounded for.
        centre: (3,) cluster centre (m, Habitat frame): the mean of its observed centres.
        extents: (3,) largest observed inlier box (m).
        count: observations merged into it.
        reliable: ``count >= reliable_count`` and the observed centres' spread ``<= reliable_spread``.
        spread: RMS distance of the observed centres from ``centre`` (m).
        decision: the decision index of its last update.
    """

    id: int
    label: str
    centre: np.ndarray
    extents: np.ndarray
    count: int
    reliable: bool
    spread: float
    decision: int

    def as_dict(self) -> dict:
        """JSON-ready (the log's and the per-episode row's form)."""
        return {"id": self.id, "label": self.label, "center": [round(float(v), 4) for v in self.centre],
                "extents": [round(float(v), 4) for v in self.extents], "count": self.count,
                "reliable": self.reliable, "spread": round(self.spread, 4), "decision": self.decision}


@dataclass(frozen=True)
class Cluster:
    """One mask's back-projected inliers: centre (3,), extents (3,), inlier and valid point counts."""

    centre: np.ndarray
    extents: np.ndarray
    inliers: int
    valid: int


class _Entry:
    def __init__(self, eid: int, label: str, c: Cluster, decision: int):
        self.id, self.label, self.decision = eid, label, decision
        self.n = 1
        self.sum = c.centre.copy()
        self.sumsq = float(c.centre @ c.centre)
        self.extents = c.extents.copy()

    @property
    def centre(self) -> np.ndarray:
        return self.sum / self.n

    @property
    def spread(self) -> float:
        m = self.centre
        return float(np.sqrt(max(self.sumsq / self.n - float(m @ m), 0.0)))

    def add(self, c: Cluster, decision: int) -> None:
        self.n += 1
        self.sum += c.centre
        self.sumsq += float(c.centre @ c.centre)
        self.extents = np.maximum(self.extents, c.extents)
        self.decision = decision


class LandmarkMemory:
    """M_S: instance masks back-projected, cleaned and merged into labelled entries (the paper's step 4).

    :meth:`cluster` turns one mask and its depth frame into a :class:`Cluster` (or a skip reason);
    :meth:`add` merges a cluster into the nearest entry of the same label within ``match_radius`` or
    creates one, so same-label instances farther apart stay separate entries. Entries persist;
    :meth:`retain` drops those of other labels (``landmark_memory: false``) and keeps them in
    :attr:`retired` for the metrics. Skips are counted by reason in :attr:`skips`.
    """

    def __init__(self, config: MemoryConfig | None = None):
        self.config = config or MemoryConfig()
        self._entries: list[_Entry] = []
        self.retired: list[LandmarkEntry] = []
        self.skips: Counter = Counter()
        self._next_id = 0

    # --- grounding ------------------------------------------------------------------------------
    def cluster(self, mask, depth, intrinsics, T_world_camera, min_depth: float, max_depth: float) -> Cluster | str:
        """The cleaned cluster of one mask, or the reason it gives none (``mask-size``, ``no-valid-depth``,
        ``too-few-points``). A mask must have the depth image's size (resample it first)."""
        cfg = self.config
        m = np.asarray(mask)
        d = np.asarray(depth)
        if m.shape != d.shape:
            raise PerceptionError(f"mask is {m.shape[1] if m.ndim > 1 else '?'}x{m.shape[0]} (WxH) but the depth image is "
                                  f"{d.shape[1]}x{d.shape[0]}: resample masks to depth pixels first")
        pts, valid = backproject_mask(d, m, intrinsics, T_world_camera, min_depth, min(max_depth, cfg.max_range))
        if valid == 0:
            return "no-valid-depth"
        if len(pts) < cfg.min_points:
            return "too-few-points"
        med = np.median(pts, axis=0)
        dist = np.linalg.norm(pts - med, axis=1)
        dmed = float(np.median(dist))
        mad = 1.4826 * float(np.median(np.abs(dist - dmed)))
        keep = dist <= dmed + cfg.outlier_mad * max(mad, 1e-3)
        inl = pts[keep]
        if len(inl) < cfg.min_points:
            return "too-few-points"
        if cfg.centre == "bbox":
            lo, hi = np.percentile(inl, [cfg.bbox_trim, 100.0 - cfg.bbox_trim], axis=0)
            centre = (lo + hi) / 2
        elif cfg.centre == "median":
            lo, hi = inl.min(axis=0), inl.max(axis=0)
            centre = np.median(inl, axis=0)
        else:
            lo, hi = inl.min(axis=0), inl.max(axis=0)
            centre = inl.mean(axis=0)
        return Cluster(np.asarray(centre, dtype=float), np.asarray(hi - lo, dtype=float), int(len(inl)), valid)

    def add(self, label: str, cluster: Cluster, decision: int) -> LandmarkEntry:
        """Merge ``cluster`` into the nearest same-label entry within ``match_radius``, else a new entry."""
        best, best_d = None, self.config.match_radius
        for e in self._entries:
            if e.label != label:
                continue
            dist = float(np.linalg.norm(e.centre - cluster.centre))
            if dist <= best_d:
                best, best_d = e, dist
        if best is None:
            best = _Entry(self._next_id, label, cluster, decision)
            self._next_id += 1
            self._entries.append(best)
        else:
            best.add(cluster, decision)
        return self._snap(best)

    def add_point(self, label: str, point, decision: int) -> LandmarkEntry:
        """A localization without a mask (``vlm-coarse``): one point, no extent."""
        p = np.asarray(point, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise PerceptionError(f"landmark {label!r}: position {p.tolist()} is not finite")
        return self.add(label, Cluster(p, np.zeros(3), 1, 1), decision)

    def ground(self, label: str, mask, obs, min_depth: float, max_depth: float, decision: int) -> LandmarkEntry | None:
        """:meth:`cluster` then :meth:`add`; a skip is counted by reason and gives ``None``. ``obs``:
        the frame the mask is of (its depth, intrinsics and pose are read, nothing else)."""
        c = self.cluster(mask, obs.depth, obs.intrinsics, obs.T_world_camera, min_depth, max_depth)
        if isinstance(c, str):
            self.skips[c] += 1
            return None
        return self.add(label, c, decision)

    # --- reading --------------------------------------------------------------------------------
    def _snap(self, e: _Entry) -> LandmarkEntry:
        cfg = self.config
        spread = e.spread
        return LandmarkEntry(e.id, e.label, e.centre, e.extents.copy(), e.n,
                             e.n >= cfg.reliable_count and spread <= cfg.reliable_spread, spread, e.decision)

    def snapshot(self) -> tuple[LandmarkEntry, ...]:
        return tuple(self._snap(e) for e in self._entries)

    def history(self) -> tuple[LandmarkEntry, ...]:
        """Every entry ever made: the retired ones' last state, then the current ones."""
        return (*self.retired, *self.snapshot())

    def reliable(self, label: str) -> bool:
        """Some entry of ``label`` is reliable."""
        return any(s.reliable for s in self.snapshot() if s.label == label)

    def retain(self, labels) -> None:
        """Keep only entries whose label is in ``labels`` (the others move to :attr:`retired`)."""
        keep = set(labels)
        gone = [e for e in self._entries if e.label not in keep]
        if gone:
            self.retired += [self._snap(e) for e in gone]
            self._entries = [e for e in self._entries if e.label in keep]

    def __len__(self) -> int:
        return len(self._entries)
