"""A run folder's file names and the readers of its files, for every package that reads run folders
(reports, episode-log scoring, replay, the API). :mod:`evaltool.runs.folder` writes these files and
documents the folder's layout and its resume rules."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from evaltool.errors import DataError
from evaltool.io.jsonfiles import load_json, loads

#: bump when the run folder's files change meaning
RUN_SCHEMA_VERSION = 1
#: part of every config hash: bumped when a change of the loop's algorithms changes the results of an
#: unchanged config, so a folder run before it is never resumed with rows from after it
#: (2: the obstacle map's automatic depth stride, 2 on RxR-CE's camera; 3: the scorer's VLN-CE defaults,
#: nDTW / SDTW with fastdtw and SPL's d0 from the episode's info.geodesic_distance)
RESULTS_VERSION = 3
MANIFEST = "manifest.json"
PREDICTIONS = "predictions.json"
TRAJECTORIES = "trajectories.jsonl"
PER_EPISODE = "per_episode.jsonl"
SUMMARY = "summary.json"
EPISODES_DIR = "episodes"
#: the result files of a run (besides its manifest and episode logs)
RUN_FILES = (PREDICTIONS, TRAJECTORIES, PER_EPISODE, SUMMARY)


def read_jsonl(path: Path, key: str = "episode_id") -> list[dict[str, Any]]:
    """The complete lines (objects with ``key``) of a JSON-lines file; a torn last line (no newline,
    bad JSON) is dropped, a bad line elsewhere is an error naming the line."""
    if not path.is_file():
        return []
    text = path.read_text()
    lines = text.split("\n")
    out = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        last = i == len(lines) - 1  # no newline after it: the write was cut short
        try:
            rec = loads(line)
        except json.JSONDecodeError as exc:
            if last:
                break
            raise DataError(f"line {i + 1}: invalid JSON ({exc.msg})", path=path) from None
        if last:
            break
        if not isinstance(rec, dict) or key not in rec:
            raise DataError(f"line {i + 1}: expected an object with {key}", path=path)
        out.append(rec)
    return out


def read_per_episode(root: str | Path) -> list[dict[str, Any]]:
    """A run folder's per-episode records (``per_episode.jsonl``; a torn last line is dropped)."""
    return read_jsonl(Path(root) / PER_EPISODE)


def read_manifest(root: Path) -> dict[str, Any] | None:
    """The run folder's manifest, ``None`` when it has none; a malformed one is a ``DataError``."""
    path = Path(root) / MANIFEST
    if not path.is_file():
        return None
    doc = load_json(path)
    if not isinstance(doc, dict):
        raise DataError("expected a JSON object", path=path)
    return doc


def require_manifest(root: str | Path) -> dict[str, Any]:
    """The run folder's manifest; a folder without one is a ``DataError``: not a run folder."""
    manifest = read_manifest(Path(root))
    if manifest is None:
        raise DataError(f"no {MANIFEST}: not a run folder", path=root)
    return manifest


def listed_files(root: str | Path) -> list[str] | None:
    """The files a run folder's manifest lists (relative), ``None`` for a folder without a manifest
    or a manifest from before the list existed."""
    manifest = read_manifest(Path(root))
    if manifest is None or not isinstance(manifest.get("files"), list):
        return None
    return [str(f) for f in manifest["files"]]
