"""The replay folder (``replay --out DIR``): every row reaches the disk as its (log, strategy) ends,
and an interrupted replay resumes (``--resume``) where it stopped.

```
DIR/manifest.json      kind evaltool.replay; status running | interrupted (interrupted_by) | complete;
                       replay_hash (strategies, options, logs with their sizes and times); counts;
                       files; start_time, end_time
DIR/per_episode.jsonl  one row per (log, strategy), appended and fsynced as each ends; rewritten in
                       strategy-then-log order when the replay completes
DIR/replay.json        the whole result, written when the replay completes
```

A folder whose ``manifest.json`` is not a replay's (a run folder's, a user's file) is never written.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError
from evaltool.runs.folder import MANIFEST, _read_jsonl, canonical_hash, read_manifest, write_atomic

KIND = "evaltool.replay"
ROWS_FILE = "per_episode.jsonl"


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def replay_hash(strategies: list[dict[str, Any]], options, sources) -> str:
    """What decides a replay's rows: the strategies, the options and the logs (path, size, mtime)."""
    logs = []
    for src in sources:
        st = Path(src.log).stat()
        logs.append([str(src.log), st.st_size, st.st_mtime_ns])
    return canonical_hash({"strategies": strategies, "options": asdict(options), "logs": logs})


def row_key(row: dict[str, Any]) -> tuple[str, str]:
    return str(row["strategy"]), str(row["log"])


class ReplayFolder:
    """Writes a replay folder row by row; ``resume``: keeps the rows of the same replay's earlier session."""

    def __init__(self, root: str | Path, key: str, *, overwrite: bool = False, resume: bool = False,
                 result_file: str = "replay.json"):
        self.root = Path(root)
        self.result_file = result_file
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError("exists and is not a folder: choose another --out", path=self.root)
        manifest = read_manifest(self.root) if self.root.is_dir() else None
        if manifest is not None and manifest.get("kind") != KIND:
            raise ConfigError(f"holds a {MANIFEST} that is not a replay's (kind {manifest.get('kind')!r}): "
                              "choose another --out", path=self.root)
        if resume and overwrite:
            raise ConfigError("--resume continues the replay in the folder, --overwrite replaces it: choose one",
                              path=self.root)
        self.rows: dict[tuple[str, str], dict[str, Any]] = {}
        if resume:
            if manifest is None:
                raise ConfigError("nothing to resume: the folder holds no replay (manifest.json)", path=self.root)
            if manifest.get("replay_hash") != key:
                raise ConfigError("holds a replay of other strategies, options or logs: --resume continues only "
                                  "the same replay; choose another --out or --overwrite", path=self.root)
            self.rows = {row_key(r): r for r in _read_jsonl(self.root / ROWS_FILE, key="strategy")}
        elif manifest is not None and not overwrite and manifest.get("status") in ("running", "interrupted"):
            raise ConfigError(f"holds an unfinished replay (status {manifest.get('status')}, "
                              f"{len(_read_jsonl(self.root / ROWS_FILE, key='strategy'))} rows): --resume continues "
                              "it, --overwrite starts over", path=self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.manifest: dict[str, Any] = {"kind": KIND, "replay_hash": key, "status": "running",
                                         "start_time": _now(), "end_time": None,
                                         "files": sorted([MANIFEST, ROWS_FILE]), "rows": len(self.rows)}
        if resume:
            self.manifest["resumed_rows"] = len(self.rows)
        write_atomic(self.root / ROWS_FILE, "".join(json.dumps(r) + "\n" for r in self.rows.values()))
        self._write_manifest()
        (self.root / (self.result_file + ".tmp")).unlink(missing_ok=True)
        if not resume:
            (self.root / self.result_file).unlink(missing_ok=True)  # an earlier replay's result (overwrite)
        self._rows = open(self.root / ROWS_FILE, "a")  # noqa: SIM115 - closed in close()

    def _write_manifest(self) -> None:
        write_atomic(self.root / MANIFEST, json.dumps(self.manifest, indent=1) + "\n")

    def add_row(self, row: dict[str, Any], text: str) -> None:
        """One finished (log, strategy): ``text`` is its JSON line."""
        self._rows.write(text + "\n")
        self._rows.flush()
        os.fsync(self._rows.fileno())
        self.rows[row_key(row)] = row
        self.manifest["rows"] = len(self.rows)

    def complete(self, rows_text: str, result_text: str) -> None:
        """The rows in their final order and the whole result; the manifest says complete."""
        self._rows.close()
        write_atomic(self.root / ROWS_FILE, rows_text)
        write_atomic(self.root / self.result_file, result_text)
        self.manifest["files"] = sorted([MANIFEST, ROWS_FILE, self.result_file])
        self.manifest["status"] = "complete"

    def close(self, stopped: BaseException | None = None):
        """Write the manifest (``interrupted`` when ``stopped``); the Interrupted to raise for a signal."""
        from evaltool.runs.runner import interrupted

        stop = None
        if stopped is not None and self.manifest["status"] == "running":
            stop = interrupted(self.manifest, stopped, f"{len(self.rows)} finished rows kept in {self.root}: rerun "
                                                       "the same command with --resume to continue")
        self.manifest["end_time"] = _now()
        self._write_manifest()
        self._rows.close()
        return stop
