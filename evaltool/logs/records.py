"""Episode <-> the JSON record of the ``/episode`` channel.

The record is the VLN-CE episode record that :mod:`evaltool.io.vlnce` reads and writes, plus
``schema_version`` and ``gt_locations``. An imported robot log may have no goal (VLN-CE files always do),
so the record is parsed with ``require_goals=False``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode
from evaltool.errors import DataError, LogError
from evaltool.io.vlnce import episode_to_dict, parse_episode
from evaltool.logs.schemas import LOG_SCHEMA_VERSION


def episode_record(episode: Episode) -> dict[str, Any]:
    rec = episode_to_dict(episode)
    rec["schema_version"] = LOG_SCHEMA_VERSION
    # the log's schema types ids as text (VLN-CE files write digits as integers)
    rec["episode_id"] = episode.episode_id
    rec["trajectory_id"] = episode.trajectory_id
    rec["split"] = episode.split
    rec["goals"] = [{"position": [float(v) for v in g.position], "radius": g.radius} for g in episode.goals]
    rec["gt_locations"] = None if episode.gt_locations is None else np.asarray(episode.gt_locations, float).tolist()
    return rec


def episode_from_record(raw: dict[str, Any], *, path: str | Path) -> Episode:
    if not isinstance(raw, dict):
        raise LogError("/episode: expected a JSON object", path=path)
    raw = dict(raw)
    version = raw.pop("schema_version", None)
    if not isinstance(version, int) or version > LOG_SCHEMA_VERSION:
        raise LogError(f"/episode: log schema version {version!r}, this reader knows <= {LOG_SCHEMA_VERSION}", path=path)
    gt = raw.pop("gt_locations", None)
    try:
        episode = parse_episode(raw, path=Path(path), index=0, split=raw.get("split"), require_goals=False)
        gt_arr = None if gt is None else np.asarray(gt, dtype=float).reshape(-1, 3)
    except (DataError, ValueError) as exc:
        raise LogError(f"/episode: {exc}", path=path) from None
    return replace(episode, gt_locations=gt_arr)
