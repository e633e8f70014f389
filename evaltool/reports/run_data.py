"""A run folder's per-episode rows and what defines its metrics, for the tables that put runs side by
side: runs must share their metric definitions (success distance from the manifest's
``config.success_distance``, DTW variant, distance kind), the dataset (cache key), the split and the
episode set; anything else is refused with the difference named."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.errors import DataError
from evaltool.io.jsonfiles import load_json
from evaltool.io.run_files import PER_EPISODE, SUMMARY, read_per_episode, require_manifest


@dataclass(frozen=True)
class RunData:
    """A run folder's per-episode rows (by episode id) and what defines its metrics."""

    path: Path
    rows: dict[str, dict[str, Any]]
    definition: dict[str, Any]
    stand_ins: tuple[str, ...]
    manifest: dict[str, Any]


def load_run_data(run_dir: str | Path, episodes: Sequence[str] | None = None) -> RunData:
    """Rows of a run folder (``per_episode.jsonl``), restricted to ``episodes`` when given (all of
    which must be there), with the definition its metrics were computed under."""
    d = Path(run_dir)
    manifest = require_manifest(d)
    if not (d / PER_EPISODE).is_file():
        raise DataError(f"no {PER_EPISODE}: the run has no finished episode", path=d)
    rows = {str(r["episode_id"]): r for r in read_per_episode(d)}
    if episodes is not None:
        lacking = [e for e in episodes if e not in rows]
        if lacking:
            raise DataError(f"{len(lacking)} of the table's episodes are not finished in this run (e.g. {lacking[0]}): "
                            "rerun `evaltool ablate` to resume it", path=d)
        rows = {e: rows[e] for e in episodes}
    summary = load_json(d / SUMMARY) if (d / SUMMARY).is_file() else {}
    cfg = manifest.get("config") or {}
    ds = manifest.get("dataset") or {}
    definition = {
        "success_distance": cfg.get("success_distance"),
        "dtw": summary.get("dtw", "exact") if isinstance(summary, dict) else "exact",
        "benchmark": ds.get("benchmark"), "split": ds.get("split"),
        "dataset": ds.get("cache_key") or ds.get("manifest_hash"),
    }
    return RunData(d, rows, definition, tuple(manifest.get("stand_ins") or ()), manifest)


def check_side_by_side(runs: Sequence[tuple[str, RunData]]) -> None:
    """Refuse runs whose metric definitions, dataset, split or episode sets differ."""
    if not runs:
        return
    name0, first = runs[0]
    for name, r in runs[1:]:
        diff = [k for k in first.definition if first.definition[k] != r.definition.get(k)]
        if diff:
            what = "; ".join(f"{k}: {first.definition[k]!r} in {name0} vs {r.definition.get(k)!r} in {name}" for k in diff)
            raise DataError(f"runs cannot share a table ({what})", path=r.path)
        if set(first.rows) != set(r.rows):
            only = sorted(set(first.rows) ^ set(r.rows))
            raise DataError(f"runs cannot share a table: episode sets differ ({len(first.rows)} in {name0} vs {len(r.rows)} "
                            f"in {name}; e.g. episode {only[0]})", path=r.path)
