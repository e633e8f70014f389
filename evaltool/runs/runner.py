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
import random
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.agent.truth import GroundTruth
from evaltool.configs import to_plain
from evaltool.data.results import ScoreResult, finite_or_none
from evaltool.datasets.builder import build_datasets
from evaltool.datasets.real import is_real_benchmark, open_real_benchmark
from evaltool.errors import ConfigError
from evaltool.frame_cache import FrameCache
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
from evaltool.metrics.perception import episode_metrics, from_block
from evaltool.paths import datasets_root
from evaltool.runs.config import RunConfig
from evaltool.runs.folder import RunFolder, canonical_hash, check_log_names, config_identity
from evaltool.runs.interrupts import checkpoint, critical, interruptible
from evaltool.runs.recording import RecordingEnv, RecordingHooks, make_recorder
from evaltool.runs.session import (
    CHECKOUT,
    RunSession,
    build_manifest,
    check_resume,
    interrupted,
    start_process,
)
from evaltool.scoring import ScoreOptions, score
from evaltool.secrets import redact
from evaltool.sim.env import SimEnv
from evaltool.sim.presets import get_preset
from evaltool.sim.render import DepthNoise, Renderer
from evaltool.sim.scene_cache import SceneCache
from evaltool.sim.sparse import SparseFrames

__all__ = ["CHECKOUT", "EpisodeReport", "RunResult", "Scenes", "episode_env", "episode_row", "episode_seed",
           "interrupted", "load_split", "run_benchmark", "run_identity", "run_one", "seed_episode"]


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


class Scenes:
    """Each scene loaded once, with the navigable map of the preset's body and a renderer; the scene,
    its floor maps and the goals' distance fields come from :class:`~evaltool.sim.scene_cache.SceneCache`.
    The renderers keep their frames in ``cache`` (``None``: none) and cast on ``threads`` threads (0:
    every core): the speed settings of whoever runs the episodes."""

    def __init__(self, root: Path, preset, *, cache: FrameCache | None = None, threads: int = 0):
        self.root, self.preset = root, preset
        self.frame_cache, self.threads = cache, int(threads)
        self._items: dict[str, tuple] = {}
        self.cache = SceneCache(root)

    def get(self, episode):
        start = np.asarray(episode.start_position, dtype=float)
        item = self._items.get(episode.scene_id)
        if item is None or not bool(item[1].is_navigable(start)):
            scene = item[0] if item is not None else self.cache.scene(episode.scene_id)
            renderer = item[2] if item is not None else Renderer(scene, cache=self.frame_cache, threads=self.threads)
            navmap = self.cache.navigable_map(scene, start, self.preset.agent_radius, self.preset.agent_height,
                                              caster=renderer.caster)
            item = (scene, navmap, renderer)
            self._items[episode.scene_id] = item
        self.cache.prepare_goals(item[1], episode.goal_positions)
        return item


def episode_env(policy, episode, scenes: Scenes, cfg: RunConfig):
    """The simulator of one episode as a run drives it: the scene from ``scenes``, the config's depth
    noise (seeded per episode), RGB only where the policy or a log reads it, and sparse frames where
    the policy reads no more between decisions, no log records frames and ``speed.sparse_frames`` is on."""
    scene, navmap, renderer = scenes.get(episode)
    noise = None
    if cfg.depth_noise is not None:
        noise = DepthNoise(**asdict(cfg.depth_noise), seed=episode_seed(cfg.seed, episode.episode_id))
    render_rgb = policy.needs_rgb or (cfg.record.enabled and cfg.record.rgb)
    sparse = not (render_rgb or cfg.record.enabled or not cfg.speed.sparse_frames)
    frames = SparseFrames(policy.frame_stride(scenes.preset), policy.frame_ceiling(scenes.preset)) if sparse else None
    return SimEnv(scene, episode, scenes.preset, navmap=navmap, renderer=renderer, noise=noise, max_steps=cfg.max_steps,
                  render_rgb=render_rgb, frames=frames)


def run_one(policy, episode, scenes: Scenes, cfg: RunConfig, folder: RunFolder | None, log_meta: dict[str, str]):
    """(trajectory or None, outcome or None, error or None, seconds) of one episode."""
    t0 = time.perf_counter()
    env = recorder = None
    try:
        env = episode_env(policy, episode, scenes, cfg)
        driven, hooks = env, EpisodeHooks()
        if cfg.record.enabled:  # mcap, an optional extra, only when recording
            recorder = make_recorder(folder.add_log(episode.episode_id), episode, cfg.record, log_meta)
            driven = RecordingEnv(env, recorder, cfg.record)
            hooks = RecordingHooks(recorder, cfg.record, driven)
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


def episode_row(episode, traj, outcome, error, seconds, score_fn) -> dict[str, Any]:
    """The ``per_episode.jsonl`` row of one finished episode (``score_fn(episodes, trajectories)``
    scores its trajectory)."""
    row: dict[str, Any] = {"episode_id": episode.episode_id, "status": "failed" if error else "ok",
                           "reason": outcome.reason if outcome else "error", "error": error}
    if traj is not None:
        metrics = score_fn([episode], {episode.episode_id: traj}).per_episode[0].metrics
        row.update({k: finite_or_none(v) for k, v in metrics.items()})
        row["collisions"] = int(traj.extras["collisions"].sum()) if "collisions" in traj.extras else None
    row["decisions"] = outcome.decisions if outcome else None
    row["stats"] = outcome.stats if outcome else {}
    if outcome is not None and "perception" in outcome.stats:
        row["perception"] = episode_metrics(from_block(episode.episode_id, outcome.stats["perception"]))
    row["seconds"] = round(seconds, 3)
    return row


def load_split(cfg: RunConfig):
    """(build, all episodes of the split, the selected ones, datasets root) of a run config; the
    split is built when missing."""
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
    policy_config = policy.describe()["config"]
    unread = policy.unread_config()
    if isinstance(policy_config, dict) and unread:  # fields no component reads cannot change a result
        policy_config = {k: ("(unread)" if k in unread else v) for k, v in policy_config.items()}
    ident = config_identity(to_plain(cfg), policy_config,
                            {"cache_key": build.report.get("cache_key"), "manifest_hash": build.report.get("manifest_hash")})
    ident["policy"] = policy.name
    return ident, canonical_hash(ident)


def run_benchmark(config: RunConfig, progress: Callable[[EpisodeReport], None] | None = None, *,
                  resume: bool = False) -> RunResult:
    """Run ``config.policy`` over the split's (selected) episodes and write the run folder; ``resume``:
    continue the run of the same config in ``config.out`` (its finished episodes are kept)."""
    if resume and not config.out:
        raise ConfigError("--resume continues the run in --out: give --out DIR (the folder of the run to continue)")
    with interruptible():  # SIGINT / SIGTERM: the manifest says interrupted, finished episodes are kept
        return _run_benchmark(config, progress, resume)


def _open_session(cfg: RunConfig, policy, build, all_eps: list, episodes: list, root: Path, preset, out: Path,
                  resume: bool) -> RunSession:
    """The run folder at ``out`` opened (``resume``: continued) with its manifest written."""
    _, chash = run_identity(cfg, policy, build)
    before = check_resume(out, chash, resume=resume, overwrite=bool(cfg.overwrite))
    # episode ids name the logs (episodes/<id>.mcap): plain names, and no foreign file in their way
    logs = check_log_names([e.episode_id for e in episodes], path=getattr(build, "episodes_path", None)) if cfg.record.enabled else ()
    with critical(hold=True):  # the folder opened and its manifest written, or a signal waits for the try
        folder = RunFolder(out, overwrite=bool(cfg.overwrite), config_hash=chash, resume=resume, logs=logs)
        manifest = build_manifest(cfg, policy, build, root, all_eps, episodes, preset)
        if resume:
            manifest["resumed"] = {"episodes": len(folder.resumed), "start_time": before.get("start_time"),
                                   "status": before.get("status"), "interrupted_by": before.get("interrupted_by")}
        return RunSession(folder, manifest)


def _run_benchmark(cfg: RunConfig, progress, resume: bool) -> RunResult:
    t_start = time.perf_counter()
    cfg = replace(cfg, speed=start_process(cfg.speed))  # the settings this run goes by, in its manifest
    policy = make_policy(cfg.policy, cfg.policy_mapping())
    build, all_eps, episodes, root = load_split(cfg)
    preset = get_preset(cfg.preset or build.report["preset"])
    out = Path(cfg.out) if cfg.out else _default_out(cfg)
    session = _open_session(cfg, policy, build, all_eps, episodes, root, preset, out, resume)
    options = ScoreOptions(distance=f"geodesic:{root}", success_distance=cfg.success_distance, n_boot=0)
    # one process on the machine: casting on every core unless told, one frame cache for the run's renderers
    scenes = Scenes(root, preset, cache=FrameCache(cfg.speed.frame_cache_bytes), threads=cfg.speed.threads_for(1))
    described = policy.describe()
    log_meta = {"policy": described["policy"], "stand_ins": json.dumps(described["stand_ins"])}
    pending = [e for e in episodes if e.episode_id not in session.rows]
    try:
        checkpoint()
        for i, ep in enumerate(pending, start=len(episodes) - len(pending)):
            seed_episode(cfg, ep.episode_id)
            traj, outcome, error, secs = run_one(policy, ep, scenes, cfg, session.folder, log_meta)
            row = episode_row(ep, traj, outcome, error, secs, lambda e, t: score(e, t, options))
            session.add(ep.episode_id, traj, row)
            if progress is not None:
                progress(EpisodeReport(i, len(episodes), ep.episode_id, row))
        summary = session.finish(cfg, root, all_eps)
    except BaseException as exc:
        stop = interrupted(session.manifest, exc, f"{len(session.rows)} finished episodes kept in {out}: rerun the "
                                                  "same command with --resume to continue")
        if stop is not None:
            raise stop from None
        raise
    finally:
        session.close(seconds=time.perf_counter() - t_start)
    m = session.manifest
    return RunResult(out, summary, m["counts"]["completed"], m["counts"]["failed"], m["seconds"],
                     tuple(m.get("warnings", ())), tuple(m.get("stand_ins") or ()))


def seed_episode(cfg: RunConfig, episode_id: str) -> None:
    """Seed numpy's and Python's global generators from (config seed, episode id) before an episode,
    so a component drawing from them gives the same result for any order, worker or executor."""
    s = episode_seed(cfg.seed, str(episode_id))
    random.seed(s)
    np.random.seed(s)  # noqa: NPY002  (the legacy global generator, for components that use it)
