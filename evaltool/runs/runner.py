"""``run_benchmark(config) -> RunResult``: a policy over a benchmark split in the simulator.

The split is built when missing (``build_datasets``, cached), each scene is loaded once (with its
navigable map and renderer), each episode runs in a fresh :class:`~evaltool.sim.env.SimEnv`, and its
results reach the run folder as soon as it ends (see :mod:`evaltool.runs.folder`). An episode that
raises is recorded with its reason and counted; its partial trajectory (if the env started) is
scored like any other (it did not STOP, so it fails). Deterministic: the same config gives the same
predictions.json.
"""

from __future__ import annotations

import json
import platform
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from evaltool.agent.configs import to_plain
from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.agent.vlm.setup import fallback_warning
from evaltool.data.results import ScoreResult
from evaltool.errors import ConfigError
from evaltool.paths import datasets_root, source_checkout
from evaltool.runs.config import RunConfig
from evaltool.runs.folder import PER_EPISODE, RUN_SCHEMA_VERSION, RunFolder, check_log_names, git_state
from evaltool.secrets import redact

#: the source checkout evaltool runs from (for the manifest's git state), None for an installed wheel
CHECKOUT = source_checkout()


@dataclass(frozen=True)
class RunResult:
    """What a run produced: its folder, the summary score, completed and failed episode counts."""

    out_dir: Path
    summary: ScoreResult
    completed: int
    failed: int
    seconds: float
    warnings: tuple[str, ...] = ()
    stand_ins: tuple[str, ...] = ()


@dataclass(frozen=True)
class EpisodeReport:
    """One finished episode, as the progress callback sees it."""

    index: int
    total: int
    episode_id: str
    row: dict[str, Any]


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _default_out(cfg: RunConfig) -> Path:
    tag = cfg.policy + (f"-{cfg.candidates}" if cfg.candidates else "")
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / cfg.benchmark / cfg.split / tag / stamp


def episode_seed(seed: int, episode_id: str) -> int:
    """The depth-noise seed of one episode: a function of the run seed and the episode id only."""
    return int(zlib.crc32(f"{seed}:{episode_id}".encode()))


def _select(episodes: list, cfg: RunConfig, path) -> list:
    if cfg.episodes:
        by_id = {e.episode_id: e for e in episodes}
        unknown = [i for i in cfg.episodes if i not in by_id]
        if unknown:
            raise ConfigError(f"unknown episode ids {', '.join(unknown[:5])} in split {cfg.split}", path=path)
        wanted = set(cfg.episodes)
        episodes = [e for e in episodes if e.episode_id in wanted]
    return episodes[: cfg.limit] if cfg.limit is not None else episodes


class _Scenes:
    """Each scene loaded once, with the navigable map of the preset's body and a renderer; the scene,
    its floor maps and the goals' distance fields come from :class:`~evaltool.sim.scene_cache.SceneCache`."""

    def __init__(self, root: Path, preset):
        from evaltool.sim.scene_cache import SceneCache

        self.root, self.preset = root, preset
        self._items: dict[str, tuple] = {}
        self.cache = SceneCache(root)

    def get(self, episode):
        import numpy as np

        from evaltool.sim.render import Renderer

        start = np.asarray(episode.start_position, dtype=float)
        item = self._items.get(episode.scene_id)
        if item is None or not bool(item[1].is_navigable(start)):
            scene = item[0] if item is not None else self.cache.scene(episode.scene_id)
            renderer = item[2] if item is not None else Renderer(scene)
            navmap = self.cache.navigable_map(scene, start, self.preset.agent_radius, self.preset.agent_height,
                                              caster=renderer.caster)
            item = (scene, navmap, renderer)
            self._items[episode.scene_id] = item
        self.cache.prepare_goals(item[1], episode.goal_positions)
        return item


def episode_env(policy, episode, scenes: _Scenes, cfg: RunConfig):
    """The simulator of one episode as a run drives it: the scene from ``scenes``, the config's depth
    noise (seeded per episode), RGB only where the policy or a log reads it, and sparse frames where
    the policy reads no more between decisions and no log records frames."""
    from evaltool.sim.env import SimEnv
    from evaltool.sim.render import DepthNoise

    scene, navmap, renderer = scenes.get(episode)
    noise = None
    if cfg.depth_noise is not None:
        noise = DepthNoise(**asdict(cfg.depth_noise), seed=episode_seed(cfg.seed, episode.episode_id))
    render_rgb = policy.needs_rgb or (cfg.record.enabled and cfg.record.rgb)
    sparse = not (render_rgb or cfg.record.enabled or not cfg.sparse_frames)
    stride = policy.frame_stride(scenes.preset) if sparse else 1
    ceiling = policy.frame_ceiling(scenes.preset) if sparse else None
    return SimEnv(
        scene, episode, scenes.preset, navmap=navmap, renderer=renderer, noise=noise, max_steps=cfg.max_steps,
        render_rgb=render_rgb, frame_stride=stride, frame_ceiling=ceiling,
    )


def _run_one(policy, episode, scenes: _Scenes, cfg: RunConfig, folder: RunFolder, log_meta: dict[str, str]):
    """(trajectory or None, outcome or None, error or None, seconds) of one episode."""
    t0 = time.perf_counter()
    env = recorder = None
    try:
        env = episode_env(policy, episode, scenes, cfg)
        driven, hooks = env, EpisodeHooks()
        if cfg.record.enabled:
            from evaltool.runs.recording import RecordingEnv, RecordingHooks, make_recorder

            recorder = make_recorder(folder.add_log(episode.episode_id), episode, cfg.record, log_meta)
            driven = RecordingEnv(env, recorder, cfg.record)
            hooks = RecordingHooks(recorder, cfg.record, driven)
        from evaltool.agent.truth import GroundTruth

        outcome = policy.run_episode(driven, hooks, truth=GroundTruth.from_env(env))
        return env.trajectory(), outcome, None, time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001  (a failed episode is recorded and counted, never dropped)
        if getattr(exc, "stops_run", False):  # a set-up no episode can get past (e.g. a VLM replay-only miss)
            raise
        traj = None
        if env is not None and getattr(env, "_started", False):
            traj = env.trajectory()
        error = exc.format() if hasattr(exc, "format") and callable(exc.format) else f"{type(exc).__name__}: {exc}"
        return traj, None, redact(error), time.perf_counter() - t0
    finally:
        if recorder is not None:
            recorder.close()


def _row(episode, traj, outcome, error, seconds, score_fn) -> dict[str, Any]:
    from evaltool.data.results import finite_or_none

    row: dict[str, Any] = {"episode_id": episode.episode_id, "status": "failed" if error else "ok",
                           "reason": outcome.reason if outcome else "error", "error": error}
    if traj is not None:
        metrics = score_fn([episode], {episode.episode_id: traj}).per_episode[0].metrics
        row.update({k: finite_or_none(v) for k, v in metrics.items()})
        row["collisions"] = int(traj.extras["collisions"].sum()) if "collisions" in traj.extras else None
    row["decisions"] = outcome.decisions if outcome else None
    row["stats"] = outcome.stats if outcome else {}
    if outcome is not None and "perception" in outcome.stats:
        from evaltool.metrics.perception import episode_metrics, from_block

        row["perception"] = episode_metrics(from_block(episode.episode_id, outcome.stats["perception"]))
    row["seconds"] = round(seconds, 3)
    return row


def load_split(cfg: RunConfig):
    """(build, all episodes of the split, the selected ones, datasets root) of a run config; the
    split is built when missing."""
    from evaltool.datasets.builder import build_datasets
    from evaltool.datasets.real import is_real_benchmark, open_real_benchmark
    from evaltool.io.vlnce import attach_gt, read_episodes, read_gt

    if is_real_benchmark(cfg.benchmark):  # VLN-CE files on the user's scans (evaltool/datasets/real.py)
        build = open_real_benchmark(cfg.benchmark, cfg.split, cfg.scenes_dir, cfg.episodes_dir)
        return build, build.episodes, build.select(cfg.episodes, cfg.limit), build.scenes_root
    root = datasets_root(cfg.datasets_root, manifests=cfg.manifest_dir)
    (build,) = build_datasets(benchmark=cfg.benchmark, split=cfg.split, manifest_dir=cfg.manifest_dir, out_root=root,
                              size=cfg.size)
    all_eps = attach_gt(read_episodes(build.episodes_path), read_gt(build.gt_path), gt_path=build.gt_path)
    return build, all_eps, _select(all_eps, cfg, build.episodes_path), root


def run_identity(cfg: RunConfig, policy, build) -> tuple[dict[str, Any], str]:
    """(what decides the run's results, its config hash): see ``runs.folder.config_identity``."""
    from evaltool.runs.folder import canonical_hash, config_identity

    policy_config = policy.describe()["config"]
    unread = policy.unread_config()
    if isinstance(policy_config, dict) and unread:  # fields no component reads cannot change a result
        policy_config = {k: ("(unread)" if k in unread else v) for k, v in policy_config.items()}
    ident = config_identity(to_plain(cfg), policy_config,
                            {"cache_key": build.report.get("cache_key"), "manifest_hash": build.report.get("manifest_hash")})
    ident["policy"] = policy.name
    return ident, canonical_hash(ident)


def build_manifest(cfg: RunConfig, policy, build, root: Path, all_eps: list, episodes: list, preset) -> dict[str, Any]:
    """The manifest of a run folder, status ``running``."""
    from evaltool.datasets.real import is_real_benchmark, real_manifest_entry

    described = policy.describe()
    manifest = {
        "schema_version": RUN_SCHEMA_VERSION,
        "kind": "evaltool.run",
        "evaltool_version": _version(),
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
        "start_time": _now(), "end_time": None, "status": "running",
        "counts": {"completed": 0, "failed": 0}, "failed": [],
    }
    if is_real_benchmark(cfg.benchmark):
        manifest["real_scenes"] = real_manifest_entry(build, episodes, cfg.episodes, preset)
    return manifest


def summarize(cfg: RunConfig, root: Path, episodes: list, trajectories: dict, manifest: dict[str, Any]) -> ScoreResult:
    """The run's summary score over the episodes with a trajectory, with notes on failed ones."""
    from evaltool.scoring import ScoreOptions, score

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


def run_benchmark(config: RunConfig, progress: Callable[[EpisodeReport], None] | None = None, *,
                  resume: bool = False) -> RunResult:
    """Run ``config.policy`` over the split's (selected) episodes and write the run folder; ``resume``:
    continue the run of the same config in ``config.out`` (its finished episodes are kept)."""
    from evaltool.runs.interrupts import interruptible

    if resume and not config.out:
        raise ConfigError("--resume continues the run in --out: give --out DIR (the folder of the run to continue)")
    with interruptible():  # SIGINT / SIGTERM: the manifest says interrupted, finished episodes are kept
        return _run_benchmark(config, progress, resume)


def check_resume(out: Path, config_hash: str, *, resume: bool, overwrite: bool) -> dict[str, Any] | None:
    """Before a run folder is opened: ``resume`` needs a run of the same config in ``out``; without
    it, an unfinished run there is refused with the flag that continues it. Returns the manifest there."""
    from evaltool.runs.folder import read_manifest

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


def count_rows(manifest: dict[str, Any], rows) -> None:
    """The manifest's ``counts`` and ``failed`` from the rows of the finished episodes."""
    rows = list(rows)
    manifest["counts"] = {"completed": sum(r["status"] == "ok" for r in rows), "failed": sum(r["status"] != "ok" for r in rows)}
    manifest["failed"] = [{"episode_id": r["episode_id"], "error": r["error"]} for r in rows if r["status"] != "ok"]


def interrupted(manifest: dict[str, Any], exc: BaseException, kept: str):
    """Mark ``manifest`` interrupted by ``exc``; the :class:`~evaltool.runs.interrupts.Interrupted` to
    raise instead of ``exc`` (saying what was kept, ``kept``), or ``None`` when ``exc`` is no signal."""
    from evaltool.runs.interrupts import as_interrupted

    stop = as_interrupted(exc)
    manifest["status"] = "interrupted"
    manifest["interrupted_by"] = stop.signal_name if stop is not None else redact(f"{type(exc).__name__}: {exc}")
    return None if stop is None else stop.with_detail(kept)


def _run_benchmark(cfg: RunConfig, progress, resume: bool) -> RunResult:
    from evaltool.frame_cache import cache_bytes
    from evaltool.reports.score_format import format_json
    from evaltool.runs.allocator import keep_freed_memory
    from evaltool.runs.interrupts import checkpoint, critical
    from evaltool.runs.recording import with_perception
    from evaltool.scoring import ScoreOptions, score
    from evaltool.sim.presets import get_preset
    from evaltool.sim.raycast import cast_threads

    t_start = time.perf_counter()
    cast_threads()  # a bad $EVALTOOL_CAST_THREADS is one line before any work, not an error per episode
    cache_bytes()  # likewise a bad $EVALTOOL_FRAME_CACHE_MB
    keep_freed_memory()  # likewise a bad $EVALTOOL_MALLOC_TUNING
    policy = make_policy(cfg.policy, cfg.policy_mapping())
    build, all_eps, episodes, root = load_split(cfg)
    preset = get_preset(cfg.preset or build.report["preset"])
    out = Path(cfg.out) if cfg.out else _default_out(cfg)
    _, chash = run_identity(cfg, policy, build)
    before = check_resume(out, chash, resume=resume, overwrite=bool(cfg.overwrite))
    # episode ids name the logs (episodes/<id>.mcap): plain names, and no foreign file in their way
    logs = check_log_names([e.episode_id for e in episodes], path=getattr(build, "episodes_path", None)) if cfg.record.enabled else ()
    with critical(hold=True):  # the folder opened and its manifest written, or a signal waits for the try below
        folder = RunFolder(out, overwrite=bool(cfg.overwrite), config_hash=chash, resume=resume, logs=logs)
        rows: dict[str, dict[str, Any]] = dict(folder.resumed)
        manifest = build_manifest(cfg, policy, build, root, all_eps, episodes, preset)
        count_rows(manifest, rows.values())
        if resume:
            manifest["resumed"] = {"episodes": len(rows), "start_time": before.get("start_time"),
                                   "status": before.get("status"), "interrupted_by": before.get("interrupted_by")}
        for r in rows.values():
            _add_usage(manifest, r.get("stats") or {})
        folder.write_manifest(manifest)
    options = ScoreOptions(distance=f"geodesic:{root}", success_distance=cfg.success_distance, n_boot=0)
    scenes = _Scenes(root, preset)
    described = policy.describe()
    log_meta = {"policy": described["policy"], "stand_ins": json.dumps(described["stand_ins"])}
    pending = [e for e in episodes if e.episode_id not in rows]
    try:
        checkpoint()
        for i, ep in enumerate(pending, start=len(episodes) - len(pending)):
            seed_episode(cfg, ep.episode_id)
            traj, outcome, error, secs = _run_one(policy, ep, scenes, cfg, folder, log_meta)
            row = _row(ep, traj, outcome, error, secs, lambda e, t: score(e, t, options))
            with critical():  # the episode is wholly on disk (prediction, then its row) or not at all
                if traj is not None:
                    folder.add_prediction(ep.episode_id, traj)
                folder.add_row(row)
                rows[ep.episode_id] = row
                count_rows(manifest, rows.values())
                _add_usage(manifest, row.get("stats") or {})
            if progress is not None:
                progress(EpisodeReport(i, len(episodes), ep.episode_id, row))
        with critical():
            folder.reorder(rows.values(), [e.episode_id for e in all_eps])  # split order, resumed or not
            scored = [e for e in all_eps if e.episode_id in rows]
            manifest["dataset"]["episodes_selected"] = len(scored)
            summary = summarize(cfg, root, scored, folder.trajectories(), manifest)
            folder.write_summary(with_perception(format_json(summary), out / PER_EPISODE, n_boot=cfg.bootstrap))
            manifest["status"] = "complete"
            warning = fallback_warning(manifest.get("vlm_usage"))
            if warning:
                manifest["warnings"] = [warning]
    except BaseException as exc:
        stop = interrupted(manifest, exc, f"{len(rows)} finished episodes kept in {out}: rerun the same command "
                                          "with --resume to continue")
        if stop is not None:
            raise stop from None
        raise
    finally:
        with critical(hold=True):
            manifest["end_time"] = _now()
            manifest["seconds"] = round(time.perf_counter() - t_start, 2)
            folder.write_manifest(manifest)
            folder.close()
    return RunResult(out, summary, manifest["counts"]["completed"], manifest["counts"]["failed"], manifest["seconds"],
                     tuple(manifest.get("warnings", ())), tuple(manifest.get("stand_ins") or ()))


def _add_usage(manifest: dict[str, Any], stats: dict[str, Any]) -> None:
    """Per-run totals of a VLM maker's per-episode accounting (``vlm_*`` / ``vlm_est_*`` row stats)."""
    for k, v in stats.items():
        if not k.startswith("vlm_") or isinstance(v, str):
            continue
        usage = manifest.setdefault("vlm_usage", {})
        if isinstance(v, bool):
            usage[k] = usage.get(k, True) and v
        elif isinstance(v, (int, float)):
            usage[k] = round(usage.get(k, 0) + v, 6)


def seed_episode(cfg: RunConfig, episode_id: str) -> None:
    """Seed numpy's and Python's global generators from (config seed, episode id) before an episode,
    so a component drawing from them gives the same result for any order, worker or executor."""
    import random

    import numpy as np

    s = episode_seed(cfg.seed, str(episode_id))
    random.seed(s)
    np.random.seed(s)  # noqa: NPY002  (the legacy global generator, for components that use it)


def _version() -> str:
    from evaltool import __version__

    return __version__
