"""The replay folder (``replay --out DIR``): every row reaches the disk as its (log, strategy) ends,
and an interrupted replay resumes (``--resume``) where it stopped.

```
DIR/replay.json        kind evaltool.replay, status running | interrupted (interrupted_by) | complete,
                       replay_hash (strategies, options, logs with their sizes and times), start_time,
                       end_time; while running: rows (finished so far); once complete: the whole result
DIR/per_episode.jsonl  one row per (log, strategy), appended and fsynced as each ends; rewritten in
                       strategy-then-log order when the replay completes
```
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError
from evaltool.io.files import write_atomic
from evaltool.io.run_files import read_jsonl
from evaltool.runs.folder import canonical_hash
from evaltool.runs.runner import interrupted

KIND = "evaltool.replay"
UNFINISHED = ("running", "interrupted")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def replay_hash(strategies: list[dict[str, Any]], options, sources) -> str:
    """What decides a replay's rows: the strategies, the options and the logs (path, size, mtime)."""
    logs = []
    for src in sources:
        st = Path(src.log).stat()
        logs.append([str(src.log), st.st_size, st.st_mtime_ns])
    return canonical_hash({"strategies": strategies, "options": asdict(options), "logs": logs})


def read_state(path: Path) -> dict[str, Any] | None:
    """A replay's ``replay.json`` (its state or its result); ``None`` when absent or not a replay's."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("kind") == KIND else None


class ReplayFolder:
    """Writes a replay folder row by row; ``resume``: keeps the rows of the same replay's earlier session.

    ``result_file`` holds the state while the replay runs and the result once it completes;
    ``rows_file`` the rows."""

    def __init__(self, root: str | Path, key: str, *, result_file: str, rows_file: str, overwrite: bool = False,
                 resume: bool = False):
        self.root = Path(root)
        self.result_path, self.rows_path = self.root / result_file, self.root / rows_file
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError("exists and is not a folder: choose another --out", path=self.root)
        if resume and overwrite:
            raise ConfigError("--resume continues the replay in the folder, --overwrite replaces it: choose one",
                              path=self.root)
        before = read_state(self.result_path)
        if before is None and self.result_path.exists() and not overwrite:
            raise ConfigError(f"holds a {result_file} that is not a replay's: pass --overwrite to replace it",
                              path=self.result_path)
        self.rows: dict[tuple[str, str], dict[str, Any]] = {}
        if resume:
            if before is None:
                raise ConfigError(f"nothing to resume: the folder holds no replay ({result_file})", path=self.root)
            if before.get("replay_hash") != key:
                raise ConfigError("holds a replay of other strategies, options or logs: --resume continues only "
                                  "the same replay; choose another --out or --overwrite", path=self.root)
            self.rows = {(str(r["strategy"]), str(r["log"])): r for r in read_jsonl(self.rows_path, key="strategy")}
        elif before is not None and not overwrite:
            if before.get("status") in UNFINISHED:
                raise ConfigError(f"holds an unfinished replay (status {before.get('status')}, "
                                  f"{len(read_jsonl(self.rows_path, key='strategy'))} rows): --resume continues it, "
                                  "--overwrite starts over", path=self.root)
            raise ConfigError(f"already holds a replay ({result_file}); pass --overwrite to replace it", path=self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.state: dict[str, Any] = {"schema_version": 1, "kind": KIND, "status": "running", "replay_hash": key,
                                      "start_time": _now(), "end_time": None, "rows": len(self.rows)}
        if resume:
            self.state["resumed_rows"] = len(self.rows)
        write_atomic(self.rows_path, "".join(json.dumps(r) + "\n" for r in self.rows.values()))
        self._write_state(self.state)
        self._rows = open(self.rows_path, "a")  # noqa: SIM115 - closed in close()

    def _write_state(self, doc: dict[str, Any]) -> None:
        write_atomic(self.result_path, json.dumps(doc, indent=1, allow_nan=False) + "\n")

    def add_row(self, row: dict[str, Any], text: str) -> None:
        """One finished (log, strategy): ``text`` is its JSON line."""
        self._rows.write(text + "\n")
        self._rows.flush()
        os.fsync(self._rows.fileno())
        self.rows[(str(row["strategy"]), str(row["log"]))] = row
        self.state["rows"] = len(self.rows)

    def complete(self, rows_text: str, result: dict[str, Any], dumps) -> None:
        """The rows in their final order, then the whole result (``dumps``: its JSON) marked complete."""
        self._rows.close()
        write_atomic(self.rows_path, rows_text)
        self.state.update(status="complete", end_time=_now())
        self.state.pop("rows")
        write_atomic(self.result_path, dumps({**result, **self.state}) + "\n")

    def close(self, stopped: BaseException | None):
        """End the session; stopped by ``stopped`` before it completed, the state says ``interrupted``
        and the Interrupted to raise for a signal is returned."""
        self._rows.close()
        if self.state["status"] == "complete" or stopped is None:
            return None
        stop = interrupted(self.state, stopped,
                           f"{len(self.rows)} finished rows kept in {self.root}: rerun the same command with "
                           "--resume to continue")
        self.state["end_time"] = _now()
        self._write_state(self.state)
        return stop
