"""``oracle``: masks from the simulator's instance image through a seeded noise model (a stand-in).

Privileged: the instance image is the current frame's, read through the ground-truth handle
(``truth.frame``); the observation it is given has none.

For each asked label, every visible object of that category (at least ``min_pixels`` pixels) gives a
mask, unless it is missed (``miss_rate``). A visible object of a look-alike category
(:data:`~evaltool.scenes.generator.catalogue.LOOKALIKE_PAIRS`) is returned under the asked label with
probability ``confusion_rate``; with probability ``false_positive_rate`` per asked label, one visible
object of an unrelated category is too. Each mask is eroded or dilated by ``boundary_px`` pixels with
probability ``boundary_rate`` (either way at even odds). Dense scope asks for every category and so
meets more look-alike pairs. Masks are at depth resolution already (the instance image is).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.configs import check_probabilities
from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.segmenters import SEGMENTERS, Segment, Segmenter
from evaltool.scenes.generator.catalogue import LOOKALIKE_PAIRS
from evaltool.scenes.lookup import scene_category

LOOKALIKES: dict[str, tuple[str, ...]] = {}
for _a, _b in LOOKALIKE_PAIRS:
    LOOKALIKES[_a] = (*LOOKALIKES.get(_a, ()), _b)
    LOOKALIKES[_b] = (*LOOKALIKES.get(_b, ()), _a)


@dataclass(frozen=True)
class OracleSegmenterConfig:
    """Attributes:
    min_pixels: an object needs this many pixels in view to be segmented (count).
    miss_rate: probability that a visible asked object gives no mask (0-1).
    confusion_rate: probability that a visible look-alike of an asked label is returned as it (0-1).
    false_positive_rate: probability per asked label of one mask of an unrelated visible object (0-1).
    boundary_px: erosion / dilation radius (pixels).
    boundary_rate: probability that a mask's boundary is eroded or dilated (0-1).
    seed: noise seed (combined with the episode id).
    """

    min_pixels: int = 50
    miss_rate: float = 0.05
    confusion_rate: float = 0.3
    false_positive_rate: float = 0.02
    boundary_px: int = 2
    boundary_rate: float = 0.5
    seed: int = 0

    def __post_init__(self):
        check_probabilities(self, ("miss_rate", "confusion_rate", "false_positive_rate", "boundary_rate"), "segmenter_config")
        if self.min_pixels < 1:
            raise ConfigError(f"segmenter_config.min_pixels = {self.min_pixels!r}: expected a count >= 1")
        if self.boundary_px < 0:
            raise ConfigError(f"segmenter_config.boundary_px = {self.boundary_px!r}: expected pixels >= 0")


@SEGMENTERS.register("oracle")
class OracleSegmenter(Segmenter):
    name = "oracle"
    Config = OracleSegmenterConfig
    privileged = True

    @property
    def stand_ins(self) -> tuple[str, ...]:
        c = self.config
        return (f"segmenter: oracle (masks from the simulator's instance image; noise: miss {c.miss_rate:g}, "
                f"look-alike confusion {c.confusion_rate:g}, false positives {c.false_positive_rate:g}, "
                f"boundary +-{c.boundary_px} px at {c.boundary_rate:g}) instead of SAM 3",)

    def _boundary(self, mask: np.ndarray) -> np.ndarray:
        import cv2

        c = self.config
        if c.boundary_px == 0 or self.rng.random() >= c.boundary_rate:
            return mask
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * c.boundary_px + 1, 2 * c.boundary_px + 1))
        op = cv2.dilate if self.rng.random() < 0.5 else cv2.erode
        return op(mask.astype(np.uint8), k).astype(bool)

    def segment(self, obs, labels: tuple[str, ...]) -> list[Segment]:
        """The masks of the current frame (``obs``; its instance image is the handle's whole frame)."""
        truth = self._truth()
        return self.segment_frames(lambda object_ids=None, pad=0: truth.frame(), labels)[0]

    def segment_frames(self, frames, labels: tuple[str, ...]) -> tuple[list[Segment], object]:
        """:meth:`segment` of the current frame, and the frame the masks are of (without its instance
        image). ``frames(object_ids=None, pad=0)`` gives it with its instance image (the handle's
        ``truth.frame``, see ``Grounding.step``). It reads only the pixels of the asked labels' and
        their look-alikes' objects, and ``boundary_px`` around them, so it first asks for those; the
        whole frame only when a false positive is drawn (its pool is every visible object)."""
        truth, c = self._truth(), self.config
        named = self._named(labels)  # a label -> the scene's category it names ("sofa" -> couch on MP3D)
        cats = tuple(dict.fromkeys(cat for lab in labels for cat in (named[lab], *LOOKALIKES.get(lab, ()))))
        obs = frames(truth.objects_in(cats), c.boundary_px)
        by_cat = self._visible_by_category(obs)
        asked = set(labels) | set(named.values())
        out: list[Segment] = []
        for label in labels:
            picks: list[tuple[int, float]] = []
            for oid in by_cat.get(named[label], []):
                if self.rng.random() >= c.miss_rate:
                    picks.append((oid, float(1.0 - 0.2 * self.rng.random())))
            for other in LOOKALIKES.get(label, ()):
                for oid in by_cat.get(other, []):
                    if self.rng.random() < c.confusion_rate:
                        picks.append((oid, float(0.4 + 0.3 * self.rng.random())))
            if self.rng.random() < c.false_positive_rate:
                if obs.extras.get("partial"):  # the pool is every visible object: the whole frame
                    obs = frames(None)
                    by_cat = self._visible_by_category(obs)
                pool = [oid for cat, oids in by_cat.items() if cat not in asked and cat not in LOOKALIKES.get(label, ())
                        for oid in oids]
                if pool:
                    picks.append((int(pool[int(self.rng.integers(len(pool)))]), float(0.3 + 0.3 * self.rng.random())))
            ids = np.asarray(obs.instance_ids)  # a partial frame's masks equal the whole frame's
            for oid, score in picks:
                out.append(Segment(label, score, self._boundary(ids == oid)))
        return out, obs.public()

    def _truth(self):
        if self.truth is None:
            raise PerceptionError("segmenter 'oracle' needs the simulator's ground truth (none given)")
        return self.truth

    def _named(self, labels: tuple[str, ...]) -> dict[str, str]:
        """Each label -> the scene category it names (:func:`~evaltool.scenes.lookup.scene_category`;
        the label itself where the scene has none), as an open-vocabulary segmenter reads a prompt."""
        cats = set(self.truth.categories)
        return {lab: scene_category(cats, lab) or lab for lab in labels}

    def _visible_by_category(self, obs) -> dict[str, list[int]]:
        if getattr(obs, "instance_ids", None) is None:
            raise PerceptionError("segmenter 'oracle' needs the frame's instance image (none rendered)")
        truth = self.truth
        visible = {oid: n for oid, n in truth.visible_objects(np.asarray(obs.instance_ids)).items()
                   if n >= self.config.min_pixels}
        by_cat: dict[str, list[int]] = {}
        for oid in sorted(visible):
            by_cat.setdefault(truth.category(oid), []).append(oid)
        return by_cat
