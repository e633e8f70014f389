"""VLN-CE episode files (R2R-CE, RxR-CE, and our generated benchmarks) and ground-truth files.

Episode file: ``{"episodes": [...]}`` (``.json`` or ``.json.gz``). Our extension fields, all optional:
``split``, ``sub_instructions`` ``[{text, landmarks, landmark_ids}]`` and ``landmarks``
``[{object_id, category, center, extents}]``. Ground truth: ``{str(episode_id): {locations, actions,
forward_steps}}``; RxR-CE names them ``{split}_{role}_gt.json.gz``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction, LandmarkAnnotation, SubInstruction
from evaltool.errors import DataError
from evaltool.io.jsonfiles import load_json, write_json
from evaltool.io.values import as_point, as_points, as_quaternion, bulk_points, require

#: gt locations must start at the episode's start position (metres)
GT_START_TOLERANCE = 1e-3

_SPLIT_RE = re.compile(r"^(?P<split>[a-z]+(?:_[a-z]+)*?)(?:_(?:guide|follower))?(?:_gt)?\.json(?:\.gz)?$")


def split_from_filename(path: str | Path) -> str | None:
    """``val_unseen.json.gz`` -> ``val_unseen``; ``val_unseen_guide_gt.json.gz`` -> ``val_unseen``."""
    m = _SPLIT_RE.match(Path(path).name)
    return m.group("split") if m else None


def _instruction(raw: Any, path: Path, record: str) -> Instruction:
    if isinstance(raw, str):
        return Instruction(text=raw)
    text = require(raw, "instruction_text", path=path, record=record, kind=str)
    timed = raw.get("timed_instruction")
    return Instruction(
        text=text,
        tokens=tuple(raw.get("instruction_tokens") or ()),
        instruction_id=None if raw.get("instruction_id") is None else str(raw["instruction_id"]),
        language=raw.get("language"),
        annotator_id=None if raw.get("annotator_id") is None else str(raw["annotator_id"]),
        edit_distance=raw.get("edit_distance"),
        timed_instruction=None if timed is None else tuple(timed),
    )


def _sub_instructions(raw: Any, path: Path, record: str) -> tuple[SubInstruction, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise DataError("field 'sub_instructions': expected a list", path=path, record=record)
    out = []
    for i, item in enumerate(raw):
        if isinstance(item, str):
            out.append(SubInstruction(text=item))
            continue
        text = require(item, "text", path=path, record=f"{record} sub_instructions[{i}]", kind=str)
        out.append(
            SubInstruction(
                text=text,
                landmarks=tuple(str(v) for v in item.get("landmarks") or ()),
                landmark_ids=tuple(str(v) for v in item.get("landmark_ids") or ()),
            )
        )
    return tuple(out)


def _landmarks(raw: Any, path: Path, record: str) -> tuple[LandmarkAnnotation, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise DataError("field 'landmarks': expected a list", path=path, record=record)
    out = []
    for i, item in enumerate(raw):
        rec = f"{record} landmarks[{i}]"
        extents = require(item, "center", path=path, record=rec) and item.get("extents")
        out.append(
            LandmarkAnnotation(
                object_id=str(require(item, "object_id", path=path, record=rec)),
                category=str(require(item, "category", path=path, record=rec)),
                center=as_point(require(item, "center", path=path, record=rec), path=path, record=rec, what="center"),
                extents=None if extents is None else as_point(extents, path=path, record=rec, what="extents"),
            )
        )
    return tuple(out)


def _metres(value: Any, *, path: Path, record: str, what: str) -> float | None:
    """A distance field (m): None, or a finite number >= 0; anything else is a DataError naming it."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
        raise DataError(f"{what}: expected a finite number >= 0 (m), found {value!r}", path=path, record=record)
    return float(value)


_KNOWN_FIELDS = {
    "episode_id", "trajectory_id", "scene_id", "start_position", "start_rotation", "goals", "instruction",
    "reference_path", "sub_instructions", "landmarks", "split", "info",
}


def parse_episode(
    raw: Any, *, path: Path, index: int, split: str | None, require_goals: bool = True, reference_path: np.ndarray | None = None
) -> Episode:
    """One episode record -> Episode (raises DataError naming file and episode).

    ``require_goals=False`` accepts a record without goals (an imported robot log); VLN-CE files
    always have one, and scoring refuses an episode without.
    """
    if not isinstance(raw, dict):
        raise DataError(f"episodes[{index}]: expected an object", path=path)
    if "episode_id" not in raw:
        raise DataError(f"episodes[{index}]: missing field 'episode_id'", path=path)
    if isinstance(raw["episode_id"], bool) or not isinstance(raw["episode_id"], (int, str)) or raw["episode_id"] == "":
        raise DataError(f"episodes[{index}]: 'episode_id' must be an integer or a non-empty string, found {raw['episode_id']!r}", path=path)
    eid = str(raw["episode_id"])
    rec = f"episode {eid}"
    goals_raw = require(raw, "goals", path=path, record=rec, kind=list) if require_goals else (raw.get("goals") or [])
    if not goals_raw and require_goals:
        raise DataError("field 'goals' is empty", path=path, record=rec)
    goals = tuple(
        Goal(
            position=as_point(require(g, "position", path=path, record=rec), path=path, record=rec, what=f"goals[{i}].position"),
            radius=_metres(g.get("radius"), path=path, record=rec, what=f"goals[{i}].radius"),
        )
        for i, g in enumerate(goals_raw)
    )
    info_raw = raw.get("info")
    if info_raw is not None and not isinstance(info_raw, dict):
        raise DataError(f"field 'info': expected an object, found {type(info_raw).__name__}", path=path, record=rec)
    info = dict(info_raw or {})
    _metres(info.get("geodesic_distance"), path=path, record=rec, what="info.geodesic_distance")  # SPL's d0
    info.update({k: v for k, v in raw.items() if k not in _KNOWN_FIELDS})
    if reference_path is None:
        ref = raw.get("reference_path")
        reference_path = as_points(ref if ref is not None else [], path=path, record=rec, what="reference_path", allow_empty=True)
    return Episode(
        episode_id=eid,
        scene_id=str(require(raw, "scene_id", path=path, record=rec, kind=str)),
        start_position=as_point(require(raw, "start_position", path=path, record=rec), path=path, record=rec, what="start_position"),
        start_rotation=as_quaternion(require(raw, "start_rotation", path=path, record=rec), path=path, record=rec, what="start_rotation"),
        goals=goals,
        instruction=_instruction(require(raw, "instruction", path=path, record=rec), path, rec),
        reference_path=reference_path,
        sub_instructions=_sub_instructions(raw.get("sub_instructions"), path, rec),
        split=raw.get("split") or split,
        landmarks=_landmarks(raw.get("landmarks"), path, rec),
        trajectory_id=None if raw.get("trajectory_id") is None else str(raw["trajectory_id"]),
        info=info,
    )


def read_episodes(path: str | Path) -> list[Episode]:
    """All episodes of a VLN-CE episode file; duplicate ids are an error."""
    p = Path(path)
    data = load_json(p)
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise DataError("not a VLN-CE episode file: expected an object with an 'episodes' list", path=p)
    split = split_from_filename(p)
    raws = data["episodes"]
    refs = None
    if all(type(r) is dict for r in raws):
        refs = bulk_points([r.get("reference_path") for r in raws])  # one conversion for all episodes
    episodes = [
        parse_episode(raw, path=p, index=i, split=split, reference_path=None if refs is None else refs[i])
        for i, raw in enumerate(raws)
    ]
    seen: dict[str, int] = {}
    for i, ep in enumerate(episodes):
        if ep.episode_id in seen:
            raise DataError(f"duplicate episode id (episodes[{seen[ep.episode_id]}] and episodes[{i}])", path=p, record=f"episode {ep.episode_id}")
        seen[ep.episode_id] = i
    if not episodes:
        raise DataError("the file holds no episodes", path=p)
    return episodes


def read_gt(path: str | Path) -> dict[str, dict[str, Any]]:
    """A gt file: ``{episode_id: {"locations": (L, 3) array, "actions": [...], "forward_steps": int}}``."""
    p = Path(path)
    data = load_json(p, reject_duplicate_keys=True, entry_marker='"locations"')
    if not isinstance(data, dict):
        raise DataError("not a VLN-CE gt file: expected an object keyed by episode id", path=p)
    out: dict[str, dict[str, Any]] = {}
    entries = list(data.values())
    bulk = None
    if all(type(e) is dict and "locations" in e for e in entries):
        bulk = bulk_points([e["locations"] for e in entries])
    for k, (key, entry) in enumerate(data.items()):
        rec = f"episode {key}"
        if bulk is not None:
            locs = bulk[k]
        else:
            locs = as_points(require(entry, "locations", path=p, record=rec), path=p, record=rec, what="locations")
        fwd = entry.get("forward_steps")
        if fwd is not None and (isinstance(fwd, bool) or not isinstance(fwd, int)):
            raise DataError(f"forward_steps: expected an integer, found {fwd!r}", path=p, record=rec)
        if fwd is not None and fwd + 1 != len(locs):
            raise DataError(f"forward_steps={fwd} but {len(locs)} locations (expected forward_steps + 1)", path=p, record=rec)
        out[str(key)] = {"locations": locs, "actions": entry.get("actions"), "forward_steps": fwd}
    return out


def _episode_inconsistent(ep: Episode, locs: np.ndarray) -> bool:
    """Whether an episode's start disagrees with its own reference path, which agrees with the gt: then
    the episode file, not the gt file, holds the bad value."""
    ref = np.asarray(ep.reference_path, dtype=float).reshape(-1, 3)
    if not len(ref):
        return False
    return bool(np.linalg.norm(ref[0] - ep.start_position) > GT_START_TOLERANCE and np.linalg.norm(ref[0] - locs[0]) <= GT_START_TOLERANCE)


def attach_gt(
    episodes: Iterable[Episode], gt: dict[str, dict[str, Any]], *, gt_path: str | Path, episodes_path: str | Path | None = None
) -> list[Episode]:
    """Episodes with ``gt_locations`` set from a gt file, checking that the file belongs to them.

    RxR-CE gt files may be keyed by instruction id; both keys are tried. An episode without an entry,
    or whose gt path does not start at its start position, means a gt file from another split or
    dataset version: an error naming the episodes.
    """
    episodes = list(episodes)
    missing: list[str] = []
    out = []
    for ep in episodes:
        entry = gt.get(ep.episode_id)
        if entry is None and ep.instruction.instruction_id is not None:
            entry = gt.get(ep.instruction.instruction_id)
        if entry is None:
            missing.append(ep.episode_id)
            out.append(ep)
            continue
        locs = entry["locations"]
        offset = float(np.linalg.norm(locs[0] - ep.start_position))
        if offset > GT_START_TOLERANCE and _episode_inconsistent(ep, locs):
            raise DataError(
                f"start_position is {offset:.3f} m from the gt path's start and from its own reference_path[0]: "
                "a bad start_position in the episode file",
                path=episodes_path,
                record=f"episode {ep.episode_id}",
            )
        if offset > GT_START_TOLERANCE:
            raise DataError(
                f"gt locations start {offset:.3f} m from the episode's start position: "
                "gt file from another split or dataset version?",
                path=gt_path,
                record=f"episode {ep.episode_id}",
            )
        out.append(replace(ep, gt_locations=locs))
    if missing:
        shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
        raise DataError(
            f"no gt entry for {len(missing)} of {len(episodes)} episodes ({shown}): gt file from another split?",
            path=gt_path,
        )
    return out


def episode_to_dict(ep: Episode) -> dict[str, Any]:
    """The VLN-CE JSON record of an episode (with our extension fields where set)."""
    instr: dict[str, Any] = {"instruction_text": ep.instruction.text, "instruction_tokens": list(ep.instruction.tokens)}
    for key in ("instruction_id", "language", "annotator_id", "edit_distance"):
        val = getattr(ep.instruction, key)
        if val is not None:
            instr[key] = val
    if ep.instruction.timed_instruction is not None:
        instr["timed_instruction"] = list(ep.instruction.timed_instruction)
    eid: Any = int(ep.episode_id) if ep.episode_id.isdigit() else ep.episode_id
    rec: dict[str, Any] = {
        "episode_id": eid,
        "trajectory_id": None if ep.trajectory_id is None else (int(ep.trajectory_id) if ep.trajectory_id.isdigit() else ep.trajectory_id),
        "scene_id": ep.scene_id,
        "start_position": [float(v) for v in ep.start_position],
        "start_rotation": [float(v) for v in ep.start_rotation],
        "info": {k: v for k, v in ep.info.items()},
        "goals": [{"position": [float(v) for v in g.position], "radius": g.radius} for g in ep.goals],
        "instruction": instr,
        "reference_path": np.asarray(ep.reference_path, dtype=float).tolist(),
    }
    if ep.split is not None:
        rec["split"] = ep.split
    if ep.sub_instructions:
        rec["sub_instructions"] = [
            {"text": s.text, "landmarks": list(s.landmarks), "landmark_ids": list(s.landmark_ids)} for s in ep.sub_instructions
        ]
    if ep.landmarks:
        rec["landmarks"] = [
            {
                "object_id": lm.object_id,
                "category": lm.category,
                "center": [float(v) for v in lm.center],
                **({} if lm.extents is None else {"extents": [float(v) for v in lm.extents]}),
            }
            for lm in ep.landmarks
        ]
    return rec


def write_episodes(path: str | Path, episodes: Iterable[Episode], **extra: Any) -> Path:
    """Write a VLN-CE episode file (gzipped when the name ends in ``.gz``)."""
    return write_json(path, {"episodes": [episode_to_dict(e) for e in episodes], **extra})


def write_gt(path: str | Path, gt: dict[str, dict[str, Any]]) -> Path:
    """Write a gt file from ``{episode_id: {"locations": (L,3), "actions": [...], "forward_steps": n}}``."""
    out = {}
    for key, entry in gt.items():
        locs = np.asarray(entry["locations"], dtype=float)
        fwd = entry.get("forward_steps")
        out[str(key)] = {
            "locations": locs.tolist(),
            "actions": [int(a) for a in entry.get("actions") or []],
            "forward_steps": int(len(locs) - 1 if fwd is None else fwd),
        }
    return write_json(path, out)
