"""Steps 3-4 of the loop for one episode: trigger, segmentation, landmark memory, and the record of
each decision that trigger precision / recall and perception cost are computed from.

:class:`Grounding` is built by the SparseNav loop per episode with the configured components; it
never decides what to query (the instruction manager does) nor acts. Its truth half (which
objects are truly visible, which of them are relevant) reads the ground truth when there is one and
only writes the record: no component's behaviour depends on it.

Privilege: the non-privileged components (a segmenter, the VLM visibility judge, the landmark memory)
get the decision's frame as an :class:`~evaltool.data.observation.Observation`, which has no instance
image; the instance image reaches only the privileged ones (the oracle segmenter, the visibility
stand-in), through the ground-truth handle (``truth.frame``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from evaltool.metrics.perception import COST_MODEL, call_passes
from evaltool.perception.memory import LandmarkEntry, LandmarkMemory
from evaltool.perception.triggers import Trigger, TriggerInput
from evaltool.scenes.lookup import relevant_ids


@dataclass(frozen=True)
class DecisionRecord:
    """What perception did at one decision (one row of the trigger P/R computation).

    Attributes:
        decision, step: decision index and actions taken so far.
        query: labels asked (the instruction query; every vocabulary label with dense scope).
        active: the active sub-instruction's labels (its landmark query, without look-ahead labels).
        lookahead: labels the instruction query adds beyond ``active`` (the next sub-goal's).
        fired: the trigger fired (z_t = 1).
        reason: the trigger's reason.
        judged: labels judged visible (the visibility stand-in), where the trigger reads it.
        visible: object ids of queried categories truly visible (``None`` without ground truth).
        relevant: visible objects relevant to the active sub-instruction (a gold landmark of an active
            label; on real scans any object of an active label's category): a trigger now is correct,
            and an object entering this set is an appearance event (``None`` without ground truth).
        prompted: the relevant objects whose category a query label names: those a call now prompts for
            (all of them but where the dense vocabulary lacks a real scan's category; ``None`` without truth).
        relevant_unlocalized: the per-decision variant's set: visible gold landmarks of a queried label
            (look-ahead included) not yet reliably localized (``None`` without ground truth).
        segments: segments returned; updated: memory entry ids they updated or created.
        skipped: segments that gave no localization (reason -> count).
        pixels, seconds: segmentation cost of this decision (pixels passed in, wall s).
        labels, encoder_passes, decoder_passes: labels prompted and the cost model's passes
            (:data:`~evaltool.metrics.perception.COST_MODEL`); 0 when it did not fire.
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
    relevant_unlocalized: tuple[int, ...] | None = None
    lookahead: tuple[str, ...] = ()
    prompted: tuple[int, ...] | None = None
    segments: int = 0
    updated: tuple[int, ...] = ()
    skipped: dict | None = None
    pixels: int = 0
    seconds: float = 0.0
    labels: int = 0
    encoder_passes: int = 0
    decoder_passes: int = 0

    def as_dict(self) -> dict:
        def ids(v):
            return None if v is None else list(v)

        return {"decision": self.decision, "step": self.step, "query": list(self.query), "active": list(self.active),
                "lookahead": list(self.lookahead), "fired": self.fired, "reason": self.reason,
                "judged": list(self.judged), "visible": ids(self.visible), "relevant": ids(self.relevant),
                "prompted": ids(self.prompted), "relevant_unlocalized": ids(self.relevant_unlocalized),
                "segments": self.segments, "updated": list(self.updated), "skipped": dict(self.skipped or {}),
                "pixels": self.pixels, "seconds": round(self.seconds, 6), "labels": self.labels,
                "encoder_passes": self.encoder_passes, "decoder_passes": self.decoder_passes}


class Grounding:
    """Trigger -> segmenter -> memory for one episode (module docstring).

    Args:
        trigger: the schedule's trigger. segmenter: the segmenter (reset for this episode).
        memory: M_S. visibility: the privileged visibility stand-in (reset), the record's truth and,
            without ``judge``, the trigger's judgement; ``None`` without truth.
        truth: the ground-truth handle (the record's truth, the instance image of the frame), or ``None``.
        depth_range: (min, max) valid depth (m). keep_memory: entries persist after their query.
        judge: who judges visibility for the trigger when not the stand-in (the VLM judge: not
            privileged, it gets the frame without its instance image).
    """

    def __init__(self, trigger: Trigger, segmenter, memory: LandmarkMemory, visibility, truth,
                 depth_range: tuple[float, float], keep_memory: bool = True, judge=None):
        self.trigger, self.segmenter, self.memory = trigger, segmenter, memory
        self.visibility, self.truth = visibility, truth
        self.judge = judge if judge is not None else visibility
        self.depth_range = depth_range
        self.keep_memory = keep_memory
        self.records: list[DecisionRecord] = []
        self.calls = 0
        self.pixels = 0
        self.seconds = 0.0
        self.labels = 0
        self.encoder_passes = 0
        self.decoder_passes = 0
        self.queried: set[str] = set()
        self.no_mask: dict[str, int] = {}
        self._gold: set[int] = set()
        self._seen_relevant: set[int] = set()
        self._relevant_cache: dict[tuple[str, ...], frozenset[int]] = {}
        # the visibility stand-in reads only the asked categories' pixels: its frame may leave out the rest
        self._targeted = truth is not None and bool(getattr(self.judge, "reads_asked_objects_only", False))
        if truth is not None:
            self._gold = {i for k in range(len(truth.sub_instructions)) for i in truth.landmark_ids(k) if truth.has(i)}
        #: how relevance is decided: the benchmark's landmark ids, or (real scans, which have none) any
        #: object of a category the instruction manager extracted (:mod:`evaltool.scenes.lookup`)
        self.relevance = "landmark ids" if self._gold or truth is None else "category"
        trigger.reset()

    def _localized(self, oid: int) -> bool:
        """Some reliable entry of the object's category lies within the match radius of it."""
        cat, c = self.truth.category(oid), self.truth.centre(oid)
        r = self.memory.config.match_radius
        return any(e.reliable and e.label == cat and float(np.linalg.norm(e.centre - c)) <= r for e in self.memory.snapshot())

    def relevant_to(self, labels: tuple[str, ...]) -> frozenset[int]:
        """Privileged: the objects relevant to a sub-instruction with these landmark labels: its gold
        landmark objects of those categories, or on real scans every object of those categories."""
        key = tuple(labels)
        out = self._relevant_cache.get(key)
        if out is None:
            if self.relevance == "category":
                out = relevant_ids(self.truth, key)
            else:
                want = set(key)
                out = frozenset(o for o in self._gold if self.truth.category(o) in want)
            self._relevant_cache[key] = out
        return out

    def step(self, index: int, step: int, frame, query: tuple[str, ...], active: tuple[str, ...],
             instruction: tuple[str, ...] | None = None, trigger_labels: tuple[str, ...] | None = None) -> DecisionRecord:
        """One decision: judge, decide, ground when fired; returns (and keeps) its record.

        ``query``: the labels asked; ``active``: the active sub-instruction's labels (relevance);
        ``instruction``: the instruction's query with its look-ahead labels (``None``: ``active``), for
        the per-decision variant of the metrics. ``trigger_labels``: the labels the trigger judges
        visibility and localization of, and whose cooldown it keeps (``None``: ``query``); the dense
        scope's on-demand schedule passes the instruction's query while it asks the segmenter for
        every category.
        ``frame``: the decision's whole observation (no instance image), or a callable ``frame()``
        giving it: what the non-privileged segmenters, the VLM judge and the memory read. The
        privileged parts take the frame with its instance image from the handle, ``truth.frame``:
        the visibility stand-in reads only the asked categories' pixels, so it asks for a frame that
        may be cast only where those objects can show (``SimEnv.observation_of``), with the handle's
        ids; so does the oracle segmenter (``segment_frames``).
        """
        public = frame if callable(frame) else (lambda: frame)
        instruction = tuple(active) if instruction is None else tuple(instruction)
        watched = tuple(query) if trigger_labels is None else tuple(trigger_labels)
        self.queried.update(instruction)
        if not self.keep_memory:
            self.memory.retain(query)
        labels = tuple(dict.fromkeys((*query, *instruction, *active, *watched)))
        judge = bool(self.trigger.needs_visibility and watched)
        record_truth = self.truth is not None and self.visibility is not None
        obs = None  # the frame with its instance image (privileged)
        rel_active = rel_instr = frozenset()
        if record_truth:
            rel_active, rel_instr = self.relevant_to(tuple(active)), self.relevant_to(instruction)
        if judge and self.judge.privileged or record_truth:
            ids = None
            if self._targeted:  # privileged ids: the asked categories' objects and the relevant ones
                extra = np.array(sorted(rel_active | rel_instr), dtype=np.int64)
                ids = np.union1d(self.truth.objects_in(labels), extra)
            obs = self.truth.frame(ids)
        judged: dict[str, bool] = {}
        if judge:
            judged = self.judge.judge(obs if self.judge.privileged else public(), watched)
        visible = relevant = unlocalized = prompted = None
        if record_truth and obs.instance_ids is not None:
            vis = self.visibility.visible(obs, labels)
            visible = tuple(sorted({o for lab in query for o in vis.get(lab, ())}))
            cand = sorted(rel_active | rel_instr)
            cats = tuple(dict.fromkeys(self.truth.category(o) for o in cand))
            more = tuple(c for c in cats if c not in vis)  # real scans: a category named unlike its label
            by_cat = {**vis, **(self.visibility.visible(obs, more) if more else {})}
            seen = {o for c in cats for o in by_cat.get(c, ())}
            relevant = tuple(o for o in sorted(rel_active) if o in seen)
            self._seen_relevant.update(relevant)
            asked = self.relevant_to(tuple(query)) if relevant else frozenset()
            prompted = tuple(o for o in relevant if o in asked)
            unlocalized = tuple(o for o in visible if o in rel_instr and not self._localized(o))
        reliable = {lab: self.memory.reliable(lab) for lab in watched}
        fired, reason = self.trigger.decide(TriggerInput(index, watched, judged, reliable))
        rec = DecisionRecord(index, step, query, tuple(active), fired, reason, tuple(k for k, v in judged.items() if v),
                             visible, relevant, unlocalized, tuple(lab for lab in instruction if lab not in active), prompted)
        if fired:
            rec = self._ground(rec, public, index, watched)
        self.records.append(rec)
        return rec

    def _segment(self, public, query: tuple[str, ...]) -> tuple[list, object, float]:
        """The segmenter's segments, the frame their masks are of (without instance image), and its
        wall time (s) without the time spent rendering frames. A segmenter with ``segment_frames``
        (the privileged oracle) asks the handle for the pixels it reads; any other gets the whole
        frame."""
        if not hasattr(self.segmenter, "segment_frames"):
            obs = public()
            t0 = time.perf_counter()
            segments = self.segmenter.segment(obs, query)
            return segments, obs, time.perf_counter() - t0
        rendering = [0.0]

        def timed(object_ids=None, pad: int = 0):
            t = time.perf_counter()
            try:
                return self.truth.frame(object_ids, pad)
            finally:
                rendering[0] += time.perf_counter() - t

        t0 = time.perf_counter()
        segments, obs = self.segmenter.segment_frames(timed, query)
        return segments, obs, time.perf_counter() - t0 - rendering[0]

    def _ground(self, rec: DecisionRecord, public, index: int, watched: tuple[str, ...]) -> DecisionRecord:
        segments, obs, secs = self._segment(public, rec.query)
        image = self.segmenter.input_image(obs)
        px = int(image.shape[0] * image.shape[1])
        enc, dec = call_passes(len(rec.query))
        self.calls += 1
        self.pixels += px
        self.seconds += secs
        self.labels += len(rec.query)
        self.encoder_passes += enc
        self.decoder_passes += dec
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
        # the trigger learns about the labels it watches (under dense scope the call also grounds the rest)
        mine = [e for e in updated if e.label in watched]
        spread_bad = any(e.spread > self.memory.config.reliable_spread for e in mine)
        self.trigger.feedback(unreliable=not mine or spread_bad)
        return replace(rec, segments=len(segments), updated=tuple(e.id for e in updated), skipped=skipped,
                       pixels=px, seconds=secs, labels=len(rec.query), encoder_passes=enc, decoder_passes=dec)

    def gold_landmarks(self) -> list[dict]:
        """The benchmark's landmark objects of this episode (for localization error), JSON-ready."""
        if self.truth is None:
            return []
        ids = self._gold if self.relevance == "landmark ids" else self._seen_relevant  # real scans: the ones seen
        return [{"id": str(i), "category": self.truth.category(i),
                 "center": [round(float(v), 4) for v in self.truth.centre(i)]} for i in sorted(ids)]

    def summary(self) -> dict:
        """The per-episode row's ``perception`` block (JSON-ready)."""
        return {"gold_landmarks": self.gold_landmarks(), "relevance": self.relevance,
                "segmentation_calls": self.calls, "segmentation_pixels": self.pixels,
                "segmentation_seconds": round(self.seconds, 6), "segmentation_labels": self.labels,
                "encoder_passes": self.encoder_passes, "decoder_passes": self.decoder_passes,
                "cost_model": COST_MODEL, "skips": dict(self.memory.skips),
                "labels_without_mask": dict(sorted(self.no_mask.items())),
                "queried_labels": sorted(self.queried),
                "decisions": [r.as_dict() for r in self.records],
                "landmarks": [e.as_dict() for e in self.memory.history()]}
