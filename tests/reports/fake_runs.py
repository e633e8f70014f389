"""Run folders written by hand (manifest + per-episode rows) for the report and gate tests."""

from __future__ import annotations

import json
from pathlib import Path


def fake_run(d: Path, srs: list[int], *, success_distance: float = 3.0, split: str = "val_unseen", cache_key: str = "k1",
             ids: list[str] | None = None, rows_label: str = "t/r", policy_config: dict | None = None) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    ids = ids or [str(i + 1) for i in range(len(srs))]
    manifest = {"schema_version": 1, "kind": "evaltool.run", "config": {"success_distance": success_distance, "policy": "sparsenav"},
                "dataset": {"benchmark": "gen-r2r", "split": split, "cache_key": cache_key}, "stand_ins": ["a stand-in"],
                "config_hash": "h", "files": ["manifest.json", "per_episode.jsonl"],
                "ablation": {"rows": [rows_label], "explicit_config": {"policy": "sparsenav", "policy_config": policy_config or {}}}}
    (d / "manifest.json").write_text(json.dumps(manifest))
    rows = []
    for i, (eid, sr) in enumerate(zip(ids, srs, strict=True)):
        rows.append({"episode_id": eid, "status": "ok", "reason": "stop" if sr or i % 2 else "step-limit", "error": None,
                     "sr": float(sr), "spl": 0.8 * sr, "ne": 1.0 if sr else 4.0 + i % 3, "osr": 1.0, "ndtw": 0.5,
                     "stats": {"follower-stuck": 12} if (not sr and i % 2 == 0) else {}})
    (d / "per_episode.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return d
