"""Steps 3-4 of the loop for one episode: trigger, segmentation, landmark memory, and the record of
each decision that trigger precision / recall and perception cost are computed from.

:class:`Grounding` is built by the SparseNav loop per episode with the configured components; it
never decides what to query (the instruction manager does) nor acts. Its ``judge`` half (which
objects are truly visible, which of them are relevant) reads the ground truth when there is one and
only writes the record: no component's behaviour depends on it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from evaltool.perception.memory import LandmarkEntry, LandmarkMemory
from evaltool.perception.triggers import Trigger, TriggerInput


@dataclass(frozen=True)
class DecisionRecord:
    """What perception did at one decision (one row of the trigger P/R computation).

    Attributes:
        decision, step: decision index and actions taken so far.
        query: labels asked (the active query; every vocabulary label with dense scope).
        active: the instruction's active labels (with the look-ahead ones at a transition).
        fired: the trigger fired (z_t = 1).
        reason: the trigger's reason.
        judged: labels judged visible (the visibility stand-in), where the trigger reads it.
        visible: object ids of queried categories truly visible (``None`` without ground truth).
        relevant: visible gold landmark objects of an active label not yet reliably localized: a
            trigger now is correct (``None`` without ground truth).
        segments: segments returned; updated: memory entry ids they updated or created.
        skipped: segments that gave no localization (reason -> count).
        pixels, seconds: segmentation cost of this decision (pixels passed in, wall s).
    """

    decision: int
    step: int
    query: tuple[str, ...]
    active: tuple[str, ...]
    fired: bool
    reason: str
    judged: tuple[str, ...]
    visible: tuple[int, ...] | None
    relevant: tuple[int, ...] | None
    segments: int = 0
    updated: tuple[int, ...] = ()
    skipped: dict | None = None
    pixels: int = 0
    seconds: float = 0.0

    def as_dict(self) -> dict:
        return {"decision": self.decision, "step": self.step, "query": list(self.query), "active": list(self.active),
                "fired": self.fired, "reason": self.reason, "judged": list(self.judged),
                "visible": None if self.visible is None else list(self.visible),
                "relevant": None if self.relevant is None else list(self.relevant),
                "segments": self.segments, "updated": list(self.updated), "skipped": dict(self.skipped or {}),
                "pixels": self.pixels, "seconds": round(self.seconds, 6)}


class Grounding:
    """Trigger -> segmenter -> memory for one episode (module docstring).

    Args:
        trigger: the schedule's trigger. segmenter: the segmenter (reset for this episode).
        memory: M_S. visibility: the visibility stand-in (reset), ``None`` when no trigger needs it
            and there is no truth. truth: the ground-truth handle for the record, or ``None``.
        depth_range: (min, max) valid depth (m). keep_memory: entries persist after their query.
    """

    def __init__(self, trigger: Trigger, segmenter, memory: LandmarkMemory, visibility, truth,
                 depth_range: tuple[float, float], keep_memory: bool = True):
        self.trigger, self.segmenter, self.memory = trigger, segmenter, memory
        self.visibility, self.truth = visibility, truth
        self.depth_range = depth_range
        self.keep_memory = keep_memory
        self.records: list[DecisionRecord] = []
        self.calls = 0
        self.pixels = 0
        self.seconds = 0.0
        self.queried: set[str] = set()
        self.no_mask: dict[str, int] = {}
        self._gold = set()
        # the visibility stand-in reads only the asked categories' pixels: its frame may leave out the rest
        self._targeted = truth is not None and bool(getattr(visibility, "reads_asked_objects_only", False))
        if truth is not None:
            self._gold = {i for k in range(len(truth.sub_instructions)) for i in truth.landmark_ids(k) if truth.has(i)}
        trigger.reset()

    def _localized(self, oid: int) -> bool:
        """Some reliable entry of the object's category lies within the match radius of it."""
        cat, c = self.truth.category(oid), self.truth.centre(oid)
        r = self.memory.config.match_radius
        return any(e.reliable and e.label == cat and float(np.linalg.norm(e.centre - c)) <= r for e in self.memory.snapshot())

    def step(self, index: int, step: int, frame, query: tuple[str, ...], active: tuple[str, ...]) -> DecisionRecord:
        """One decision: judge, decide, ground when fired; returns (and keeps) its record.

        ``frame``: the decision's observation, or a callable ``frame(object_ids=None, pad=0)``
        giving it: the whole frame, or with object ids one that may be cast only where those objects
        can show and ``pad`` pixels around (``SimEnv.observation_of``). The visibility stand-in
        reads only the asked categories' pixels, so it gets the latter (with the truth handle's ids);
        so does the oracle segmenter (``segment_frames``); any other segmenter gets the whole frame.
        """
        frames = frame if callable(frame) else (lambda object_ids=None, pad=0: frame)
        self.queried.update(active)
        if not self.keep_memory:
            self.memory.retain(query)
        labels = tuple(dict.fromkeys((*query, *active)))
        judge = bool(self.trigger.needs_visibility and query)
        record_truth = self.truth is not None and self.visibility is not None
        obs = None
        if judge or record_truth:
            obs = frames(self.truth.objects_in(labels) if self._targeted else None)  # privileged ids
        judged: dict[str, bool] = {}
        if judge:
            judged = self.visibility.judge(obs, query)
        visible = relevant = None
        if record_truth and obs.instance_ids is not None:
            vis = self.visibility.visible(obs, labels)
            visible = tuple(sorted({o for lab in query for o in vis.get(lab, ())}))
            act = set(active)
            relevant = tuple(sorted(o for o in visible if o in self._gold and self.truth.category(o) in act
                                    and not self._localized(o)))
        reliable = {lab: self.memory.reliable(lab) for lab in query}
        fired, reason = self.trigger.decide(TriggerInput(index, query, judged, reliable))
        rec = DecisionRecord(index, step, query, active, fired, reason, tuple(k for k, v in judged.items() if v),
                             visible, relevant)
        if fired:
            rec = self._ground(rec, frames, index)
        self.records.append(rec)
        return rec

    def _segment(self, frames, query: tuple[str, ...]) -> tuple[list, object, float]:
        """The segmenter's segments, the frame their masks are of, and its wall time (s) without
        the time spent rendering frames. A segmenter with ``segment_frames`` (the oracle) asks for
        the pixels it reads; any other gets the whole frame."""
        if not hasattr(self.segmenter, "segment_frames"):
            obs = frames(None)
            t0 = time.perf_counter()
            segments = self.segmenter.segment(obs, query)
            return segments, obs, time.perf_counter() - t0
        rendering = [0.0]

        def timed(object_ids=None, pad: int = 0):
            t = time.perf_counter()
            try:
                return frames(object_ids, pad)
            finally:
                rendering[0] += time.perf_counter() - t

        t0 = time.perf_counter()
        segments, obs = self.segmenter.segment_frames(timed, query)
        return segments, obs, time.perf_counter() - t0 - rendering[0]

    def _ground(self, rec: DecisionRecord, frames, index: int) -> DecisionRecord:
        from dataclasses import replace

        segments, obs, secs = self._segment(frames, rec.query)
        image = self.segmenter.input_image(obs)
        px = int(image.shape[0] * image.shape[1])
        self.calls += 1
        self.pixels += px
        self.seconds += secs
        updated: list[LandmarkEntry] = []
        skipped: dict[str, int] = {}
        lo, hi = self.depth_range
        for s in segments:
            if s.position is not None:
                updated.append(self.memory.add_point(s.label, s.position, index))
                continue
            before = dict(self.memory.skips)
            e = self.memory.ground(s.label, s.mask, obs, lo, hi, index)
            if e is None:
                reason = next(k for k, v in self.memory.skips.items() if v != before.get(k, 0))
                skipped[reason] = skipped.get(reason, 0) + 1
            else:
                updated.append(e)
        answered = {s.label for s in segments}
        for lab in rec.query:  # an unknown label or a category not in view: counted, not an error
            if lab not in answered:
                self.no_mask[lab] = self.no_mask.get(lab, 0) + 1
        spread_bad = any(e.spread > self.memory.config.reliable_spread for e in updated)
        self.trigger.feedback(unreliable=not updated or spread_bad)
        return replace(rec, segments=len(segments), updated=tuple(e.id for e in updated), skipped=skipped,
                       pixels=px, seconds=secs)

    def gold_landmarks(self) -> list[dict]:
        """The benchmark's landmark objects of this episode (for localization error), JSON-ready."""
        if self.truth is None:
            return []
        return [{"id": str(i), "category": self.truth.category(i),
                 "center": [round(float(v), 4) for v in self.truth.centre(i)]} for i in sorted(self._gold)]

    def summary(self) -> dict:
        """The per-episode row's ``perception`` block (JSON-ready)."""
        return {"gold_landmarks": self.gold_landmarks(),"segmentation_calls": self.calls, "segmentation_pixels": self.pixels,
                "segmentation_seconds": round(self.seconds, 6), "skips": dict(self.memory.skips),
                "labels_without_mask": dict(sorted(self.no_mask.items())),
                "queried_labels": sorted(self.queried),
                "decisions": [r.as_dict() for r in self.records],
                "landmarks": [e.as_dict() for e in self.memory.history()]}
