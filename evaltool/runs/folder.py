"""The run folder: what ``run_benchmark`` writes, and how nothing finished is lost.

```
<out>/manifest.json       schema version, versions, commit, config, seeds, preset, policy, dataset, times, status
<out>/predictions.json    R2R-CE leaderboard format, rewritten (atomically) after every episode
<out>/per_episode.jsonl   one row per episode, appended and flushed as each completes
<out>/summary.json        the ScoreResult JSON (as ``evaltool score --format json`` prints it)
<out>/episodes/<id>.mcap  with --record: one episode log per episode
```
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import ConfigError

#: bump when the run folder's files change meaning
RUN_SCHEMA_VERSION = 1
MANIFEST = "manifest.json"
PREDICTIONS = "predictions.json"
PER_EPISODE = "per_episode.jsonl"
SUMMARY = "summary.json"
EPISODES_DIR = "episodes"


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it over ``path``."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def leaderboard_records(traj) -> list[dict[str, Any]]:
    """R2R-CE leaderboard records of a trajectory: the start pose, then one per action; ``stop``
    true only on the final record and only when STOP was called."""
    n = len(traj.positions)
    heads = traj.headings if traj.headings is not None else np.zeros(n)
    return [{"position": [float(v) for v in traj.positions[i]], "heading": float(heads[i]),
             "stop": bool(traj.stop_called and i == n - 1)} for i in range(n)]


class RunFolder:
    """Writes one run folder; per-episode results reach the disk as each episode completes."""

    def __init__(self, root: str | Path, *, overwrite: bool = False):
        self.root = Path(root)
        if (self.root / MANIFEST).exists() and not overwrite:
            raise ConfigError("the folder already holds a run (manifest.json): choose another --out or --overwrite",
                              path=self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        for name in (PREDICTIONS, PER_EPISODE, SUMMARY):
            (self.root / name).unlink(missing_ok=True)
        self._predictions: list[str] = []
        self._rows = open(self.root / PER_EPISODE, "a")

    @property
    def episodes_dir(self) -> Path:
        d = self.root / EPISODES_DIR
        d.mkdir(exist_ok=True)
        return d

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        write_atomic(self.root / MANIFEST, json.dumps(manifest, indent=1) + "\n")

    def add_prediction(self, episode_id: str, traj) -> None:
        """Append one episode to predictions.json (the file is always complete JSON)."""
        self._predictions.append(f"{json.dumps(str(episode_id))}: {json.dumps(leaderboard_records(traj))}")
        write_atomic(self.root / PREDICTIONS, "{\n" + ",\n".join(self._predictions) + "\n}\n")

    def add_row(self, row: dict[str, Any]) -> None:
        self._rows.write(json.dumps(row) + "\n")
        self._rows.flush()
        os.fsync(self._rows.fileno())

    def write_summary(self, text: str) -> None:
        write_atomic(self.root / SUMMARY, text + "\n")

    def close(self) -> None:
        self._rows.close()


def git_state(start: Path | None = None) -> dict[str, Any]:
    """The checkout's commit and whether tracked files differ from it; nulls outside a git checkout."""
    import subprocess

    cwd = start or Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return {"commit": None, "dirty": None}
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd,
                                capture_output=True, text=True, timeout=10)
        return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
