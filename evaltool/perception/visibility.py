"""The privileged visibility stand-in (in the paper the decision model judges visibility) and its
settings. Its truth half (:meth:`VisibilityModel.visible`) also decides which triggers were correct.
It reads the instance image of a :class:`~evaltool.data.observation.TruthFrame`, which only the
ground-truth handle hands out (``truth.frame``)."""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from evaltool.configs import check_probabilities
from evaltool.errors import ConfigError, PerceptionError
from evaltool.scenes.lookup import scene_category


@dataclass(frozen=True)
class VisibilityConfig:
    """Attributes:
    min_pixels: an object counts as visible when it covers at least this many pixels of the instance
        image (depth resolution; count). Also the truth threshold of trigger precision/recall.
    miss_rate: probability that a visible queried object is judged not visible (0-1).
    false_alarm_rate: probability that a queried label none of whose objects is visible is judged
        visible (0-1).
    seed: seed of the judgement noise (combined with the episode id).
    """

    min_pixels: int = 100
    miss_rate: float = 0.05
    false_alarm_rate: float = 0.02
    seed: int = 0

    def __post_init__(self):
        if self.min_pixels < 1:
            raise ConfigError(f"visibility.min_pixels = {self.min_pixels!r}: expected a count >= 1")
        check_probabilities(self, ("miss_rate", "false_alarm_rate"), "visibility")


class VisibilityModel:
    """The privileged, seeded visibility judgement (a stand-in for the decision model's).

    :meth:`visible` is the truth: the object ids of the category each label names covering at least
    ``min_pixels`` pixels of the instance image. :meth:`judge` is the noisy judgement a trigger
    reads: a label with a visible object is judged visible unless missed (``miss_rate``); a label
    without one is judged visible with probability ``false_alarm_rate``.
    """

    privileged = True
    #: :meth:`visible` and :meth:`judge` read only the pixels of the asked labels' objects
    reads_asked_objects_only = True

    def __init__(self, config: VisibilityConfig | None = None):
        self.config = config or VisibilityConfig()
        self.truth = None
        self.rng = np.random.default_rng(0)

    @property
    def stand_ins(self) -> tuple[str, ...]:
        c = self.config
        return (f"visibility: privileged seeded stand-in (instance-image pixel count >= {c.min_pixels}, miss "
                f"{c.miss_rate:g}, false alarm {c.false_alarm_rate:g}) instead of the decision model's judgement",)

    def reset(self, episode_id: str, truth) -> None:
        if truth is None:
            raise PerceptionError("the visibility stand-in needs the simulator's ground truth (none given)")
        self.truth = truth
        self._categories = frozenset(truth.categories)
        self._named: dict[str, str] = {}
        self.rng = np.random.default_rng([self.config.seed, zlib.crc32(str(episode_id).encode())])

    def named(self, label: str) -> str:
        """The scene category a label names (itself, its canonical name, a plural's singular: a real
        scan's ``couch`` for "sofa"; :func:`~evaltool.scenes.lookup.scene_category`), else the label."""
        cat = self._named.get(label)
        if cat is None:
            cat = self._named[label] = scene_category(self._categories, label) or label
        return cat

    def visible(self, obs, labels) -> dict[str, tuple[int, ...]]:
        """Label -> visible object ids of the category it names (truth); ``obs``: a ``TruthFrame``."""
        seen = self.truth.visible_objects(obs.instance_ids)
        by_cat: dict[str, list[str]] = {}
        for lab in labels:
            by_cat.setdefault(self.named(str(lab)), []).append(lab)
        out: dict[str, list[int]] = {lab: [] for lab in labels}
        for oid, n in sorted(seen.items()):
            if n >= self.config.min_pixels:
                for lab in by_cat.get(self.truth.category(oid), ()):
                    out[lab].append(oid)
        return {k: tuple(v) for k, v in out.items()}

    def judge(self, obs, labels) -> dict[str, bool]:
        """Label -> judged visible (noisy; draws one random number per label)."""
        truth = self.visible(obs, labels)
        out = {}
        for lab in labels:
            r = self.rng.random()
            out[lab] = bool(r >= self.config.miss_rate) if truth[lab] else bool(r < self.config.false_alarm_rate)
        return out
