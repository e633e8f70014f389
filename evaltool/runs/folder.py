"""The run folder: what ``run_benchmark`` and ``evaltool ablate`` write, and how nothing finished is lost.

```
<out>/manifest.json        schema version, versions, commit, config (+ its hash), seeds, preset, policy,
                           dataset, times, status, and ``files``: every file of the run, relative
<out>/predictions.json     R2R-CE leaderboard format, rewritten (atomically) after every episode
<out>/trajectories.jsonl   one trajectory per episode (positions, headings, stop, logged distances),
                           appended and fsynced as each completes: what a resumed run re-scores from
<out>/per_episode.jsonl    one row per episode, appended and flushed as each completes (written last:
                           an episode with a row is finished)
<out>/summary.json         the ScoreResult JSON (as ``evaltool score --format json`` prints it)
<out>/episodes/<id>.mcap   with --record: one episode log per episode
```

Resume (:meth:`RunFolder.open` with ``resume=True``): a folder whose manifest carries the same
``config_hash`` keeps its finished episodes (those with a row); a torn last line (kill -9 during a
write) is dropped; a prediction or trajectory without a row is dropped and its episode runs again.
A folder of another config is refused unless ``overwrite``. A folder without ``manifest.json`` that
holds run files is never treated as empty: it is refused unless ``overwrite``, and then only the files
a run writes are removed.

What a run removes or replaces is only what an earlier run wrote: the files its manifest lists (or,
without a manifest or a list, the standard names above and episode logs with evaltool's MCAP
profile). Any other file is kept; one in the way of a file the run writes (a raw robot recording at
``episodes/<id>.mcap``, a ``per_episode.jsonl`` the manifest does not list) is refused, ``overwrite``
or not. Episode ids that name log files are plain names (:func:`check_log_names`).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.trajectory import Trajectory
from evaltool.errors import ConfigError
from evaltool.io.files import write_atomic
from evaltool.io.jsonfiles import loads
from evaltool.io.outputs import check_plain_name, is_episode_log
from evaltool.io.run_files import (
    EPISODES_DIR,
    MANIFEST,
    PER_EPISODE,
    PREDICTIONS,
    RESULTS_VERSION,
    RUN_FILES,
    RUN_SCHEMA_VERSION,
    SUMMARY,
    TRAJECTORIES,
    read_jsonl,
    read_manifest,
)


def canonical_hash(obj: Any) -> str:
    """sha256 of the canonical JSON of ``obj`` (sorted keys, no whitespace)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def config_identity(config_plain: dict[str, Any], policy_config: Any, dataset_key: Any) -> dict[str, Any]:
    """What decides a run's per-episode results: the fields hashed into ``config_hash``.

    The run config without where it is written or which episodes are selected (``out``,
    ``overwrite``, ``limit``, ``episodes``, ``bootstrap``, ``record``, folders, ``speed``, which
    changes no result (:mod:`evaltool.runs.speed`), and ``size``, which the cache key carries), the
    policy's resolved config (defaults filled in), the dataset's cache key, the folder schema and
    :data:`RESULTS_VERSION`. So a run extended to more episodes, or a table rerun with a different
    episode count, resumes the same folder.
    """
    skip = {"out", "overwrite", "limit", "episodes", "bootstrap", "record", "datasets_root", "manifest_dir",
            "policy_config", "candidates", "speed", "size"}  # size: in the dataset's cache key
    return {"schema": RUN_SCHEMA_VERSION, "results": RESULTS_VERSION,
            "run": {k: v for k, v in config_plain.items() if k not in skip},
            "policy_config": policy_config, "dataset": dataset_key}


def leaderboard_records(traj) -> list[dict[str, Any]]:
    """R2R-CE leaderboard records of a trajectory: the start pose, then one per action; ``stop``
    true only on the final record and only when STOP was called."""
    n = len(traj.positions)
    heads = traj.headings if traj.headings is not None else np.zeros(n)
    return [{"position": [float(v) for v in traj.positions[i]], "heading": float(heads[i]),
             "stop": bool(traj.stop_called and i == n - 1)} for i in range(n)]


def trajectory_record(traj) -> dict[str, Any]:
    """A JSON line of ``trajectories.jsonl``: everything the scorer reads, floats exact (repr)."""
    return {"episode_id": str(traj.episode_id), "positions": np.asarray(traj.positions, float).tolist(),
            "headings": None if traj.headings is None else np.asarray(traj.headings, float).tolist(),
            "stop_called": bool(traj.stop_called), "num_actions": traj.num_actions,
            "distance_to_goal": None if traj.distance_to_goal is None else np.asarray(traj.distance_to_goal, float).tolist(),
            "collisions": None if "collisions" not in traj.extras else np.asarray(traj.extras["collisions"], bool).tolist()}


def trajectory_from_record(rec: dict[str, Any]):
    """The :class:`~evaltool.data.trajectory.Trajectory` of a ``trajectories.jsonl`` line."""
    extras = {} if rec.get("collisions") is None else {"collisions": np.array(rec["collisions"], dtype=bool)}
    return Trajectory(
        episode_id=str(rec["episode_id"]), positions=np.array(rec["positions"], dtype=float).reshape(-1, 3),
        stop_called=bool(rec["stop_called"]), num_actions=rec.get("num_actions"),
        headings=None if rec.get("headings") is None else np.array(rec["headings"], dtype=float),
        distance_to_goal=None if rec.get("distance_to_goal") is None else np.array(rec["distance_to_goal"], dtype=float),
        extras=extras,
    )


def read_trajectories(root: str | Path) -> list:
    """A run folder's trajectories (``trajectories.jsonl``), as :class:`~evaltool.data.trajectory.Trajectory`."""
    return [trajectory_from_record(rec) for rec in read_jsonl(Path(root) / TRAJECTORIES)]


def run_files_present(root: Path) -> list[str]:
    """Files of a run (by name) that exist in ``root``: what a folder without a manifest must not lose
    (the standard names, and episode logs evaltool wrote: an MCAP of another kind is not a run file)."""
    root = Path(root)
    found = [n for n in RUN_FILES if (root / n).exists()]
    logs = root / EPISODES_DIR
    if logs.is_dir():
        found += sorted(f"{EPISODES_DIR}/{p.name}" for p in logs.glob("*.mcap") if is_episode_log(p))
    return found


def log_name(episode_id: str) -> str:
    """The run folder's relative path of an episode's log."""
    return f"{EPISODES_DIR}/{episode_id}.mcap"


def check_log_names(episode_ids: Iterable[str], *, path: str | Path | None = None) -> list[str]:
    """The episode ids whose logs a run writes (``episodes/<id>.mcap``), each checked as a plain name
    (``path``: the episode file they come from)."""
    return [check_plain_name(str(e), key="episode_id", path=path, record=f"episode {e!r}") for e in episode_ids]


def _listed(manifest: dict[str, Any] | None) -> set[str]:
    """The files (relative) a manifest lists."""
    listed = (manifest or {}).get("files")
    return {str(f) for f in listed if isinstance(f, str)} if isinstance(listed, list) else set()


def _owned(root: Path, manifest: dict[str, Any] | None) -> set[str]:
    """The files (relative) an earlier run may have written in ``root``: its manifest's list, the
    standard names and episode logs with evaltool's profile (what a run from before the list, or one
    killed between creating a file and listing it, leaves)."""
    return _listed(manifest) | {*run_files_present(root), MANIFEST}


class RunFolder:
    """Writes one run folder; per-episode results reach the disk as each episode completes.

    ``RunFolder(root, overwrite=...)`` starts a fresh run; :meth:`open` also resumes one.
    """

    def __init__(self, root: str | Path, *, overwrite: bool = False, config_hash: str | None = None,
                 resume: bool = False, logs: Iterable[str] = ()):
        self.root = Path(root)
        logs = check_log_names(logs)
        self.config_hash = config_hash
        self.resumed: dict[str, dict[str, Any]] = {}
        self._predictions: dict[str, str] = {}
        self._trajectories: dict[str, dict[str, Any]] = {}
        self.files: set[str] = {MANIFEST}
        self._manifest: dict[str, Any] | None = None  # the last manifest written, rewritten as files are added
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError("exists and is not a folder: choose another output folder", path=self.root)
        manifest = read_manifest(self.root)
        keep = False
        if manifest is not None:
            same = config_hash is not None and manifest.get("config_hash") == config_hash
            if resume and same:
                keep = True
            elif not overwrite:
                if resume:
                    raise ConfigError(
                        f"the folder holds a run of another config (config_hash {str(manifest.get('config_hash'))[:12]} "
                        f"vs {str(config_hash)[:12]}): choose another folder or force it (--force) to start over",
                        path=self.root)
                raise ConfigError("the folder already holds a run (manifest.json): choose another --out or --overwrite",
                                  path=self.root)
        else:
            present = run_files_present(self.root)
            if present and not overwrite:
                raise ConfigError(f"holds run files ({', '.join(present[:4])}{', ...' if len(present) > 4 else ''}) but no "
                                  "manifest.json: not treated as empty; move them away or --overwrite", path=self.root)
        self._check_in_the_way(manifest, logs)
        self.root.mkdir(parents=True, exist_ok=True)
        if keep:
            self._manifest = manifest  # the earlier run's, until the runner writes this one's
            self._load(manifest)
        else:
            self._wipe(manifest)
        self._rows = open(self.root / PER_EPISODE, "a")
        self._traj_file = open(self.root / TRAJECTORIES, "a")
        self.files.update((PER_EPISODE, TRAJECTORIES))

    @classmethod
    def open(cls, root: str | Path, *, config_hash: str, resume: bool = True, overwrite: bool = False) -> RunFolder:
        """A run folder keyed by ``config_hash``: resumed when it holds the same config."""
        return cls(root, overwrite=overwrite, config_hash=config_hash, resume=resume)

    def _check_in_the_way(self, manifest: dict[str, Any] | None, logs: list[str]) -> None:
        """Refuse, before anything changes, a file this run would write that no earlier run wrote."""
        if not self.root.is_dir():
            return
        owned = _owned(self.root, manifest)
        for name in (*RUN_FILES, *(log_name(e) for e in logs)):
            p = self.root / name
            if p.is_symlink() or p.is_dir():
                kind = "a link" if p.is_symlink() else "a folder"
                raise ConfigError(f"{name} is {kind} where the run writes a file; move it away", path=self.root)
            if p.exists() and name not in owned:
                raise ConfigError(f"{name} is in the way of a log the run writes and was not written by a run here "
                                  "(not an evaltool episode log, not in the manifest's files); move it away or choose "
                                  "another --out (--overwrite removes only a run's own files)", path=self.root)

    def _wipe(self, manifest: dict[str, Any] | None) -> None:
        """Remove the files the manifest lists and the standard names (never an episode log a manifest
        does not list; without a list, only logs with evaltool's profile), nothing else."""
        root = self.root.resolve()
        has_list = isinstance((manifest or {}).get("files"), list)
        for name in (_listed(manifest) if has_list else set(run_files_present(self.root))) | set(RUN_FILES):
            p = self.root / name
            if p.is_symlink() or not p.is_file() or p.name == MANIFEST:
                continue  # a link is never followed out of the folder, nor removed
            if root in p.resolve().parents:
                p.unlink()

    def _load(self, manifest: dict[str, Any]) -> None:
        """Keep the finished episodes: rows, and their trajectories and predictions."""
        rows = read_jsonl(self.root / PER_EPISODE)
        trajs = {str(r["episode_id"]): r for r in read_jsonl(self.root / TRAJECTORIES)}
        preds: dict[str, Any] = {}
        if (self.root / PREDICTIONS).is_file():
            try:
                preds = loads((self.root / PREDICTIONS).read_text())
            except json.JSONDecodeError:
                preds = {}  # rebuilt below from the trajectories
        for row in rows:
            eid = str(row["episode_id"])
            self.resumed[eid] = row
            if eid in trajs:
                self._trajectories[eid] = trajs[eid]
                records = preds.get(eid) or leaderboard_records(trajectory_from_record(trajs[eid]))
                self._predictions[eid] = f"{json.dumps(eid)}: {json.dumps(records)}"
        self.files.update(str(f) for f in manifest.get("files", []) if isinstance(f, str))
        self.files.discard(SUMMARY)
        (self.root / SUMMARY).unlink(missing_ok=True)
        # rewrite the appended files with exactly the kept lines (drops torn or orphaned ones)
        write_atomic(self.root / PER_EPISODE, "".join(json.dumps(r) + "\n" for r in self.resumed.values()))
        write_atomic(self.root / TRAJECTORIES, "".join(json.dumps(t) + "\n" for t in self._trajectories.values()))
        self._write_predictions()

    @property
    def episodes_dir(self) -> Path:
        d = self.root / EPISODES_DIR
        d.mkdir(exist_ok=True)
        return d

    def add_log(self, episode_id: str) -> Path:
        """The path of an episode's log, listed as one of this run's files."""
        (name,) = check_log_names([episode_id])
        path = self.episodes_dir / f"{name}.mcap"
        if path.is_symlink() or (path.exists() and log_name(name) not in self.files and not is_episode_log(path)):
            raise ConfigError(f"{log_name(name)} exists and was not written by this run; move it away", path=self.root)
        self._list(log_name(name))
        return path

    def trajectories(self) -> dict[str, Any]:
        """The trajectories of the finished episodes, by id (resumed ones included)."""
        return {eid: trajectory_from_record(rec) for eid, rec in self._trajectories.items()}

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        self._manifest = manifest
        manifest["files"] = sorted(self.files)
        if self.config_hash is not None:
            manifest["config_hash"] = self.config_hash
        write_atomic(self.root / MANIFEST, json.dumps(manifest, indent=1) + "\n")

    def _list(self, name: str) -> None:
        """Add ``name`` to the run's files before it is created, the manifest on disk rewritten with it:
        a run killed at any moment leaves no file of its own that its manifest does not list."""
        if name in self.files:
            return
        self.files.add(name)
        if self._manifest is not None:
            self.write_manifest(self._manifest)

    def _write_predictions(self) -> None:
        self._list(PREDICTIONS)
        write_atomic(self.root / PREDICTIONS, "{\n" + ",\n".join(self._predictions.values()) + "\n}\n")

    def add_prediction(self, episode_id: str, traj) -> None:
        """Append one episode to predictions.json (the file is always complete JSON) and its
        trajectory to trajectories.jsonl."""
        eid = str(episode_id)
        rec = trajectory_record(traj)
        self._traj_file.write(json.dumps(rec) + "\n")
        self._traj_file.flush()
        os.fsync(self._traj_file.fileno())
        self._trajectories[eid] = rec
        self._predictions[eid] = f"{json.dumps(eid)}: {json.dumps(leaderboard_records(traj))}"
        self._write_predictions()

    def add_row(self, row: dict[str, Any]) -> None:
        """The episode's row: written last, it marks the episode finished."""
        self._rows.write(json.dumps(row) + "\n")
        self._rows.flush()
        os.fsync(self._rows.fileno())

    def reorder(self, rows: Iterable[dict[str, Any]], order: list[str]) -> None:
        """Rewrite rows, trajectories and predictions in ``order`` (the split's episode order), so a
        run's files do not depend on which episode finished first."""
        rank = {eid: i for i, eid in enumerate(order)}
        by_rank = sorted(rows, key=lambda r: rank.get(str(r["episode_id"]), len(rank)))
        self._rows.close()
        self._traj_file.close()
        write_atomic(self.root / PER_EPISODE, "".join(json.dumps(r) + "\n" for r in by_rank))
        ids = [str(r["episode_id"]) for r in by_rank]
        write_atomic(self.root / TRAJECTORIES,
                     "".join(json.dumps(self._trajectories[i]) + "\n" for i in ids if i in self._trajectories))
        self._predictions = {i: self._predictions[i] for i in ids if i in self._predictions}
        self._write_predictions()
        self._rows = open(self.root / PER_EPISODE, "a")
        self._traj_file = open(self.root / TRAJECTORIES, "a")

    def write_summary(self, text: str) -> None:
        self._list(SUMMARY)
        write_atomic(self.root / SUMMARY, text + "\n")

    def close(self) -> None:
        self._rows.close()
        self._traj_file.close()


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
