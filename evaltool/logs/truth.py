"""Per-frame visibility truth in episode logs (privileged): what a replay needs to score triggers.

A simulator run recorded with ``--record`` writes, for every recorded frame, the object instances in
view with their pixel counts (from the rendered instance image) and the benchmark's active
sub-instruction with its landmark ids, on ``/truth/visibility``; the first time an object is seen its
category and centre go on ``/truth/objects`` (for landmark localization error). Trigger
precision/recall of a replay is then computed from the log alone, without a simulator.

The *active sub-instruction* here is the benchmark's, not the agent's estimate: the agent's progress
along the reference path (the index of the nearest dense ground-truth location, never decreasing)
placed among the sub-instructions' path boundaries (each boundary: the path point nearest the
sub-instruction's annotated landmarks, searched forward from the previous boundary; the last one ends
at the goal). A sub-instruction whose landmarks carry no annotated centre gets an equal share of the
path. This is a stand-in for a human annotation of "which step is the agent on", and is named so.

Robot logs have no instance image: a sidecar file of per-frame visible labels supplies the truth
instead (:func:`load_sidecar`, documented in docs/replay.md).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import DataError, LogError
from evaltool.io.jsonfiles import loads
from evaltool.logs import schemas as S
from evaltool.logs.protobuf import encode_raw_image

#: how the active sub-instruction of the truth is defined (logged in the log's records)
ACTIVE_DEFINITION = "reference-path progress (nearest gt location, monotone) vs sub-instruction landmark boundaries"
SIDECAR_VERSION = 1


def encode_instances(t_ns: int, instance_ids) -> bytes:
    """A ``foxglove.RawImage`` (16UC1, object id + 1, 0 = no object) of an instance image."""
    ids = np.asarray(instance_ids)
    if ids.size and int(ids.max()) >= 65535:
        raise LogError(f"{S.TRUTH_INSTANCES.topic}: object id {int(ids.max())} does not fit 16UC1 (max 65534)")
    raw = np.ascontiguousarray(np.where(ids >= 0, ids + 1, 0), dtype="<u2")
    h, w = raw.shape
    return encode_raw_image(t_ns, S.CAMERA_FRAME, w, h, "16UC1", 2 * w, raw)


def decode_instances(raw) -> np.ndarray:
    """(H, W) int32 object ids (-1 = none) of a decoded ``/truth/instances`` RawImage."""
    if raw.encoding != "16UC1":
        raise LogError(f"{S.TRUTH_INSTANCES.topic}: unexpected encoding {raw.encoding!r} (expected 16UC1)")
    row = raw.step // 2 if raw.step else raw.width
    arr = np.frombuffer(raw.data, dtype="<u2", count=row * raw.height).reshape(raw.height, row)[:, : raw.width]
    return arr.astype(np.int32) - 1


def log_ground_truth(track: TruthTrack, episode, goal_distance=None):
    """A :class:`~evaltool.agent.truth.GroundTruth` handle from a log's truth: the objects it saw and the
    episode record's annotated landmarks (category, centre), the gold sub-instructions and, where given, a
    goal distance. Privileged."""
    from types import SimpleNamespace

    # the layer contract's one ignored import (pyproject.toml): the handle lives in agent until it moves below logs
    from evaltool.agent.truth import GroundTruth

    objects = {int(lm.object_id): SimpleNamespace(category=lm.category, center=np.asarray(lm.center, dtype=float))
               for lm in episode.landmarks if str(lm.object_id).lstrip("-").isdigit()}  # gold landmarks, seen or not
    objects.update({int(k): SimpleNamespace(category=o["category"], center=o["center"]) for k, o in track.objects.items()
                    if str(k).lstrip("-").isdigit()})
    return GroundTruth(objects, tuple(episode.sub_instructions), goal_distance, str(episode.episode_id))


class ReferenceProgress:
    """The benchmark's active sub-instruction at a pose (see the module doc); privileged."""

    privileged = True

    def __init__(self, episode):
        path = episode.gt_locations if episode.gt_locations is not None and len(episode.gt_locations) else episode.reference_path
        path = np.asarray(path, dtype=float).reshape(-1, 3)
        self.subs = tuple(episode.sub_instructions)
        self.path_xz = path[:, [0, 2]]
        self.progress = 0
        centres = {str(lm.object_id): np.asarray(lm.center, dtype=float) for lm in episode.landmarks}
        n, last = len(self.subs), max(len(path) - 1, 0)
        bounds: list[int] = []
        lo = 0
        for k, sub in enumerate(self.subs):
            if k == n - 1:
                b = last
            else:
                pts = [centres[i] for i in sub.landmark_ids if i in centres]
                if pts and lo <= last:
                    c = np.stack(pts)[:, [0, 2]]
                    d = np.linalg.norm(self.path_xz[lo:, None, :] - c[None], axis=2).min(axis=1)
                    b = lo + int(np.argmin(d))
                else:
                    b = max(lo, int(round((k + 1) * last / n)))
            bounds.append(b)
            lo = b
        self.bounds = np.asarray(bounds, dtype=np.int64)

    def update(self, position) -> tuple[int | None, int]:
        """(active sub-instruction index or ``None`` when the episode has none, path progress index)."""
        if len(self.path_xz):
            p = np.asarray(position, dtype=float).reshape(3)[[0, 2]]
            nearest = int(np.argmin(np.linalg.norm(self.path_xz - p, axis=1)))
            self.progress = max(self.progress, nearest)
        if not self.subs:
            return None, self.progress
        k = int(np.searchsorted(self.bounds, self.progress, side="left"))
        return min(k, len(self.subs) - 1), self.progress


class TruthRecorder:
    """Writes ``/truth/visibility`` per recorded frame and ``/truth/objects`` when an object is first seen.

    Privileged: it reads the episode's :class:`~evaltool.agent.truth.GroundTruth` handle (visibility from
    the instance image, categories, centres) and the episode's reference path and landmark annotations.
    """

    privileged = True

    def __init__(self, recorder, episode, truth, instances: bool = True):
        self._rec = recorder
        self._instances = instances
        self._truth = truth
        self._progress = ReferenceProgress(episode)
        self._subs = tuple(episode.sub_instructions)
        self._seen: set[int] = set()

    def on_objects(self, object_ids, step_index: int) -> None:
        """``/truth/objects`` for the ids not written yet (category, centre): objects seen in a logged
        frame, and the objects the loop's record found relevant (so a log without frames still lets
        ``score RUN_DIR`` match memory entries on real scans, which have no annotated landmarks)."""
        gt = self._truth
        new = [int(i) for i in object_ids if int(i) not in self._seen]
        if new:
            self._seen.update(new)
            self._rec.on_record(S.TRUTH_OBJECTS, step_index, {"objects": [
                {"id": str(i), "category": gt.category(i), "center": [float(v) for v in gt.centre(i)]} for i in new]})

    def on_frame(self, obs, step_index: int, position) -> None:
        if obs.instance_ids is None:
            return
        gt = self._truth
        visible = gt.visible_objects(obs.instance_ids)  # object id -> pixels, ids ascending
        self.on_objects(visible, step_index)
        if self._instances:
            t = self._rec.time_ns(step_index)
            self._rec.on_image(S.TRUTH_INSTANCES, step_index, encode_instances(t, obs.instance_ids))
        active, progress = self._progress.update(position)
        landmark_ids = list(self._subs[active].landmark_ids) if active is not None else []
        h, w = np.asarray(obs.instance_ids).shape[:2]
        self._rec.on_record(S.TRUTH_VISIBILITY, step_index, {
            "step_index": int(step_index),
            "source": "instance_image",
            "image_pixels": int(h * w),
            "objects": [{"id": str(i), "category": gt.category(i), "pixels": int(c)} for i, c in sorted(visible.items())],
            "active_index": active,
            "active_landmark_ids": landmark_ids,
            "progress_index": int(progress),
        })


# --- reading ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FrameTruth:
    """What was visible in one frame and what the active sub-instruction refers to.

    Attributes:
        step_index: the step of the frame.
        keys: object keys in view (object ids for logs, labels for sidecars).
        labels: category of each key.
        pixels: pixel count of each key (``None`` per key where a sidecar gives only labels).
        relevant: keys the active sub-instruction refers to (its landmark ids, or a sidecar's labels).
        active_index: the active sub-instruction (``None`` where unknown).
    """

    step_index: int
    keys: tuple[str, ...]
    labels: tuple[str, ...]
    pixels: tuple[int | None, ...]
    relevant: tuple[str, ...]
    active_index: int | None = None

    def visible(self, min_pixels: int) -> dict[str, str]:
        """key -> label of the objects with at least ``min_pixels`` pixels (all, where counts are unknown)."""
        return {k: lab for k, lab, p in zip(self.keys, self.labels, self.pixels, strict=True) if p is None or p >= min_pixels}


@dataclass
class TruthTrack:
    """The truth of one log: per-step frames and the objects' centres (where known); privileged."""

    source: str  # "log" or "sidecar:<path>"
    frames: dict[int, FrameTruth] = field(default_factory=dict)
    objects: dict[str, dict[str, Any]] = field(default_factory=dict)  # key -> {category, center, extents}
    privileged = True

    def at(self, step_index: int) -> FrameTruth | None:
        """The truth of the latest frame at or before ``step_index``."""
        best = None
        for s in self.frames:
            if s <= step_index and (best is None or s > best):
                best = s
        return None if best is None else self.frames[best]


def read_truth(reader) -> TruthTrack | None:
    """The log's visibility truth, or ``None`` when it has none (e.g. an imported robot log)."""
    vis = reader.messages(S.TRUTH_VISIBILITY.topic)
    if not vis:
        return None
    track = TruthTrack(source="log")
    for t, m in reader.messages(S.TRUTH_OBJECTS.topic):
        for o in m.get("objects", []):
            try:
                track.objects[str(o["id"])] = {"category": str(o["category"]), "center": np.asarray(o["center"], float).reshape(3),
                                               "extents": None if o.get("extents") is None else np.asarray(o["extents"], float)}
            except (KeyError, TypeError, ValueError) as exc:
                raise LogError(f"{S.TRUTH_OBJECTS.topic} at t={t} ns: malformed object entry ({exc})", path=reader.path) from None
    for t, m in vis:
        try:
            objs = m["objects"]
            track.frames[int(m["step_index"])] = FrameTruth(
                step_index=int(m["step_index"]), keys=tuple(str(o["id"]) for o in objs),
                labels=tuple(str(o.get("category", "")) for o in objs), pixels=tuple(int(o["pixels"]) for o in objs),
                relevant=tuple(str(i) for i in m.get("active_landmark_ids") or ()),
                active_index=None if m.get("active_index") is None else int(m["active_index"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise LogError(f"{S.TRUTH_VISIBILITY.topic} at t={t} ns: malformed truth record ({exc})", path=reader.path) from None
    return track


def sidecar_path(log_path: str | Path) -> Path:
    """Where a log's sidecar truth is looked for: ``<log>.truth.json`` beside it."""
    p = Path(log_path)
    return p.parent / f"{p.stem}.truth.json"


def load_sidecar(path: str | Path, steps: Mapping[int, int] | None = None) -> TruthTrack:
    """Truth from a sidecar file of per-frame visible object labels (for robot logs).

    Format (JSON): ``{"version": 1, "frames": [{"step_index": 0, "visible": ["chair", {"label": "table",
    "pixels": 1200}], "relevant": ["chair"]}, ...]}``; ``relevant`` (optional) names the visible labels the
    active instruction step refers to. Keys are labels, so two chairs in view count as one. ``steps``
    (log time ns -> step index) lets a frame give ``"t_ns"`` instead of ``"step_index"``.
    """
    p = Path(path)
    try:
        doc = loads(p.read_text())
    except OSError as exc:
        raise DataError(f"cannot read the truth sidecar ({exc.strerror})", path=p) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON at line {exc.lineno}: {exc.msg}", path=p) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise DataError("a truth sidecar is an object with a 'frames' list", path=p)
    if doc.get("version", SIDECAR_VERSION) != SIDECAR_VERSION:
        raise DataError(f"sidecar version {doc.get('version')!r}; this reader knows {SIDECAR_VERSION}", path=p)
    unknown = sorted(set(doc) - {"version", "frames", "note"})
    if unknown:
        raise DataError(f"unknown key {unknown[0]!r}; valid keys: frames, note, version", path=p)
    track = TruthTrack(source=f"sidecar:{p.name}")
    for i, f in enumerate(doc["frames"]):
        if not isinstance(f, dict):
            raise DataError("expected an object per frame", path=p, record=f"frames[{i}]")
        bad = sorted(set(f) - {"step_index", "t_ns", "visible", "relevant"})
        if bad:
            raise DataError(f"unknown key {bad[0]!r}; valid keys: relevant, step_index, t_ns, visible", path=p, record=f"frames[{i}]")
        if isinstance(f.get("step_index"), int) and not isinstance(f.get("step_index"), bool):
            step = int(f["step_index"])
        elif isinstance(f.get("t_ns"), int) and steps is not None and int(f["t_ns"]) in steps:
            step = steps[int(f["t_ns"])]
        else:
            raise DataError("each frame needs an integer step_index (or a t_ns equal to a logged frame's time)", path=p,
                            record=f"frames[{i}]")
        labels, pixels = [], []
        for v in f.get("visible", []):
            if isinstance(v, str) and v.strip():
                labels.append(v.strip())
                pixels.append(None)
            elif isinstance(v, dict) and isinstance(v.get("label"), str) and v["label"].strip() and \
                    (v.get("pixels") is None or (isinstance(v["pixels"], int) and v["pixels"] >= 0)):
                labels.append(v["label"].strip())
                pixels.append(v.get("pixels"))
            else:
                raise DataError(f"visible entry {v!r}: expected a label or {{label, pixels >= 0}}", path=p, record=f"frames[{i}]")
        relevant = f.get("relevant", [])
        if not isinstance(relevant, list) or not all(isinstance(r, str) for r in relevant):
            raise DataError("relevant: expected a list of labels", path=p, record=f"frames[{i}]")
        if step in track.frames:
            raise DataError(f"step_index {step} given twice", path=p, record=f"frames[{i}]")
        track.frames[step] = FrameTruth(step, tuple(labels), tuple(labels), tuple(pixels), tuple(r.strip() for r in relevant))
    return track
