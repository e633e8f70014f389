"""One run folder as a runner fills it: opened with its manifest, an episode at a time, finished, closed.

``evaltool run`` (:mod:`evaltool.runs.runner`) drives one :class:`RunSession`, ``evaltool ablate``
(:mod:`evaltool.ablate.runner`) one per distinct run of its tables; both start their process with
:func:`start_process` before any work. Each episode reaches the disk whole (its prediction, its row,
the manifest's counts) or not at all; a finished session reorders the rows into split order and writes
the summary; an interrupted one says so in its manifest, and its finished episodes are kept for a resume.
"""

from __future__ import annotations

import platform
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from evaltool import __version__
from evaltool.agent.vlm.setup import fallback_warning
from evaltool.configs import to_plain
from evaltool.data.results import ScoreResult
from evaltool.datasets.real import is_real_benchmark, real_manifest_entry
from evaltool.errors import ConfigError
from evaltool.io.run_files import PER_EPISODE, RUN_SCHEMA_VERSION, read_manifest
from evaltool.paths import source_checkout
from evaltool.reports.score_format import format_json
from evaltool.runs.allocator import keep_freed_memory
from evaltool.runs.folder import RunFolder, git_state
from evaltool.runs.interrupts import as_interrupted, critical
from evaltool.runs.recording import with_perception
from evaltool.runs.speed import SpeedConfig, with_environment
from evaltool.scoring import ScoreOptions, score
from evaltool.secrets import redact

#: the source checkout evaltool runs from (for the manifest's git state), None for an installed wheel
CHECKOUT = source_checkout()


def now() -> str:
    """The current UTC time as the manifests write it."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def start_process(speed: SpeedConfig) -> SpeedConfig:
    """Before any work of a run or an ablation session: ``speed`` with the environment's overrides (a
    bad one is one line now, not an error per episode), and glibc's allocator tuned as it says in this
    process (the spawned workers apply the same settings themselves)."""
    resolved = with_environment(speed)
    keep_freed_memory(resolved.malloc_tuning)
    return resolved


def check_resume(out: Path, config_hash: str, *, resume: bool, overwrite: bool) -> dict[str, Any] | None:
    """Before a run folder is opened: ``resume`` needs a run of the same config in ``out``; without
    it, an unfinished run there is refused with the flag that continues it. Returns the manifest there."""
    manifest = read_manifest(out) if out.is_dir() else None
    if resume and overwrite:
        raise ConfigError("--resume continues the run in the folder, --overwrite replaces it: choose one", path=out)
    if resume:
        if manifest is None:
            raise ConfigError("nothing to resume: the folder holds no run (manifest.json)", path=out)
        if manifest.get("config_hash") != config_hash:
            raise ConfigError(f"holds a run of another config (config_hash {str(manifest.get('config_hash'))[:12]} vs "
                              f"{config_hash[:12]}): --resume continues only the same config; choose another --out "
                              "or --overwrite", path=out)
    elif manifest is not None and not overwrite and manifest.get("status") in ("running", "interrupted"):
        done = (manifest.get("counts") or {})
        raise ConfigError(f"holds an unfinished run (status {manifest.get('status')}, "
                          f"{int(done.get('completed') or 0) + int(done.get('failed') or 0)} episodes recorded): "
                          "--resume continues it, --overwrite starts over", path=out)
    return manifest


def build_manifest(cfg, policy, build, root: Path, all_eps: list, episodes: list, preset) -> dict[str, Any]:
    """The manifest of a run folder, status ``running``."""
    described = policy.describe()
    manifest = {
        "schema_version": RUN_SCHEMA_VERSION,
        "kind": "evaltool.run",
        "evaltool_version": __version__,
        "git": git_state(CHECKOUT),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "config": to_plain(cfg),
        "seeds": {"run": cfg.seed, "depth_noise": "crc32(f'{run}:{episode_id}')" if cfg.depth_noise else None,
                  "bootstrap": 0},
        "preset": to_plain(preset),
        **{k: described[k] for k in ("policy", "decision_maker", "candidate_set", "semantic_scope")},
        "policy_config": described["config"],
        "stand_ins": described["stand_ins"],
        "unread_config": policy.unread_config(),
        "dataset": {"benchmark": cfg.benchmark, "split": cfg.split, "size": cfg.size, "manifest_hash": build.report.get("manifest_hash"),
                    "cache_key": build.report.get("cache_key"), "episodes_file": str(build.episodes_path),
                    "gt_file": str(build.gt_path), "scenes_root": str(root), "episodes_in_split": len(all_eps),
                    "episodes_selected": len(episodes)},
        "distance": f"logged (simulator geodesic); fallback geodesic:{root}",
        "start_time": now(), "end_time": None, "status": "running",
        "counts": {"completed": 0, "failed": 0}, "failed": [],
    }
    if is_real_benchmark(cfg.benchmark):
        manifest["real_scenes"] = real_manifest_entry(build, episodes, cfg.episodes, preset)
    return manifest


def count_rows(manifest: dict[str, Any], rows) -> None:
    """The manifest's ``counts`` and ``failed`` from the rows of the finished episodes."""
    rows = list(rows)
    manifest["counts"] = {"completed": sum(r["status"] == "ok" for r in rows), "failed": sum(r["status"] != "ok" for r in rows)}
    manifest["failed"] = [{"episode_id": r["episode_id"], "error": r["error"]} for r in rows if r["status"] != "ok"]


def add_usage(manifest: dict[str, Any], stats: dict[str, Any]) -> None:
    """Per-run totals of a VLM maker's per-episode accounting (``vlm_*`` / ``vlm_est_*`` row stats)."""
    for k, v in stats.items():
        if not k.startswith("vlm_") or isinstance(v, str):
            continue
        usage = manifest.setdefault("vlm_usage", {})
        if isinstance(v, bool):
            usage[k] = usage.get(k, True) and v
        elif isinstance(v, (int, float)):
            usage[k] = round(usage.get(k, 0) + v, 6)


def interrupted(manifest: dict[str, Any], exc: BaseException, kept: str):
    """Mark ``manifest`` interrupted by ``exc``; the :class:`~evaltool.runs.interrupts.Interrupted` to
    raise instead of ``exc`` (saying what was kept, ``kept``), or ``None`` when ``exc`` is no signal."""
    stop = as_interrupted(exc)
    manifest["status"] = "interrupted"
    manifest["interrupted_by"] = stop.signal_name if stop is not None else redact(f"{type(exc).__name__}: {exc}")
    return None if stop is None else stop.with_detail(kept)


def summarize(cfg, root: Path, episodes: list, trajectories: dict, manifest: dict[str, Any]) -> ScoreResult:
    """The run's summary score over the episodes with a trajectory, with notes on failed ones."""
    scored = [e for e in episodes if e.episode_id in trajectories]
    unscored = [e.episode_id for e in episodes if e.episode_id not in trajectories]
    if not scored:
        raise ConfigError("no episode produced a trajectory: nothing to score (see per_episode.jsonl)", path=cfg.out)
    summary = score(scored, {e.episode_id: trajectories[e.episode_id] for e in scored},
                    ScoreOptions(distance=f"geodesic:{root}", success_distance=cfg.success_distance, n_boot=cfg.bootstrap, seed=0))
    summary.notes.extend(manifest.get("real_scenes", {}).get("notes", []))
    if manifest["counts"]["failed"]:
        summary.notes.append(f"{manifest['counts']['failed']} episodes failed (see manifest.json 'failed')")
    if unscored:
        summary.notes.append(f"{len(unscored)} failed episodes have no trajectory and are not scored: {', '.join(unscored[:10])}")
    return summary


class RunSession:
    """A run folder being filled: ``folder`` (opened by the caller, resumed rows in it), its
    ``manifest`` (built by :func:`build_manifest`, with whatever the caller adds) and the ``rows`` of
    its finished episodes by id. Making one counts the resumed rows and writes the manifest; call it
    inside ``critical(hold=True)`` with the folder's opening."""

    def __init__(self, folder: RunFolder, manifest: dict[str, Any]):
        self.folder, self.manifest = folder, manifest
        self.rows: dict[str, dict[str, Any]] = dict(folder.resumed)
        count_rows(manifest, self.rows.values())
        for r in self.rows.values():
            add_usage(manifest, r.get("stats") or {})
        folder.write_manifest(manifest)

    @property
    def running(self) -> bool:
        return self.manifest.get("status") == "running"

    def add(self, episode_id: str, trajectory, row: dict[str, Any]) -> None:
        """One finished episode, wholly on disk (prediction, then its row, then the counts) or not at all."""
        with critical():
            if trajectory is not None:
                self.folder.add_prediction(episode_id, trajectory)
            self.folder.add_row(row)
            self.rows[episode_id] = row
            count_rows(self.manifest, self.rows.values())
            add_usage(self.manifest, row.get("stats") or {})
            self.folder.write_manifest(self.manifest)

    def finish(self, cfg, root: Path, all_eps: list, *, summary_required: bool = True) -> ScoreResult | None:
        """The rows in split order, the summary written, status ``complete``. A session where no episode
        produced a trajectory raises (``summary_required``), or keeps the reason in the manifest's
        ``summary_error`` (the rows, with their errors, are the record) and returns ``None``."""
        summary = None
        with critical():
            self.folder.reorder(self.rows.values(), [e.episode_id for e in all_eps])  # split order, resumed or not
            selected = [e for e in all_eps if e.episode_id in self.rows]
            self.manifest["dataset"]["episodes_selected"] = len(selected)
            try:
                summary = summarize(cfg, root, selected, self.folder.trajectories(), self.manifest)
                self.folder.write_summary(with_perception(format_json(summary), self.folder.root / PER_EPISODE,
                                                          n_boot=cfg.bootstrap))
            except ConfigError as exc:
                if summary_required:
                    raise
                self.manifest["summary_error"] = exc.message
            self.manifest["status"] = "complete"
            warning = fallback_warning(self.manifest.get("vlm_usage"))
            if warning:
                self.manifest["warnings"] = [warning]
        return summary

    def close(self, seconds: float | None = None) -> None:
        """The end time (and ``seconds``, when given) in the manifest, written; the folder closed."""
        with critical(hold=True):
            self.manifest["end_time"] = now()
            if seconds is not None:
                self.manifest["seconds"] = round(seconds, 2)
            self.folder.write_manifest(self.manifest)
            self.folder.close()
