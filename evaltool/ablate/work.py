"""Work units of the ablation runner and the code a worker runs on them.

A :class:`Unit` is one scene's share of the pending episodes, of any number of runs: the worker loads
the scene and its navigable map once (and keeps it for later units of the same scene) and runs each
(run, episode) pair. It returns :class:`EpisodeDone` results; it never writes a run folder (the
parent does). Each episode is seeded from (the run's seed, the episode id) before it starts, so its
result does not depend on the worker, the order or the executor.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.agent.policy import make_policy
from evaltool.frame_cache import FrameCache
from evaltool.runs.allocator import keep_freed_memory
from evaltool.runs.runner import Scenes, episode_row, run_one, seed_episode
from evaltool.runs.speed import SpeedConfig
from evaltool.scoring import ScoreOptions, score
from evaltool.sim.presets import get_preset


@dataclass(frozen=True)
class RunWork:
    """What a worker needs to run episodes of one run: its config (with the session's speed settings),
    datasets root and preset name."""

    config: Any  # RunConfig (record disabled)
    root: str
    preset: str


@dataclass(frozen=True)
class Unit:
    """One scene's (run key, episode) pairs; ``index`` numbers the unit within a session."""

    index: int
    scene_id: str
    items: tuple[tuple[str, Any], ...]  # (run key, Episode)


@dataclass(frozen=True)
class EpisodeDone:
    """One finished episode: its run, trajectory (``None`` when it failed before starting) and row;
    ``frames``: its sparse frames (cast, from the worker's frame cache), which the row leaves out
    (they depend on what the worker ran before, the row does not)."""

    run: str
    episode_id: str
    trajectory: Any
    row: dict[str, Any]
    frames: tuple[int, int] = (0, 0)


class Worker:
    """Per-process state: policies by run, scenes by (root, preset); built lazily, kept across units.
    One of ``workers`` processes on this machine: it casts rays on its share of the cores and keeps
    every scene's frames in one cache, by the session's speed settings (the same in every run's config)."""

    def __init__(self, runs: dict[str, RunWork], workers: int = 1):
        self.runs = runs
        speed = next((w.config.speed for w in runs.values()), SpeedConfig())
        keep_freed_memory(speed.malloc_tuning)
        self.frame_cache = FrameCache(speed.frame_cache_bytes)
        self.threads = speed.threads_for(workers)
        self._policies: dict[str, Any] = {}
        self._scenes: dict[tuple[str, str], Scenes] = {}

    def _policy(self, key: str):
        if key not in self._policies:
            cfg = self.runs[key].config
            self._policies[key] = make_policy(cfg.policy, cfg.policy_mapping())
        return self._policies[key]

    def _scene_cache(self, work: RunWork) -> Scenes:
        k = (work.root, work.preset)
        if k not in self._scenes:
            self._scenes[k] = Scenes(Path(work.root), get_preset(work.preset), cache=self.frame_cache, threads=self.threads)
        return self._scenes[k]

    def run_unit(self, unit: Unit):
        """Yield an :class:`EpisodeDone` per item of ``unit``, as each finishes."""
        for key, episode in unit.items:
            work = self.runs[key]
            cfg = work.config
            policy = self._policy(key)
            seed_episode(cfg, episode.episode_id)
            cast0, cached0 = self.frame_cache.kind_counts()
            traj, outcome, error, secs = run_one(policy, episode, self._scene_cache(work), cfg, None, {})
            cast1, cached1 = self.frame_cache.kind_counts()
            frames = (cast1 - cast0, cached1 - cached0)
            options = ScoreOptions(distance=f"geodesic:{work.root}", success_distance=cfg.success_distance, n_boot=0)
            row = episode_row(episode, traj, outcome, error, secs, lambda e, t, o=options: score(e, t, o))
            yield EpisodeDone(key, str(episode.episode_id), traj, row, frames)


# --- process-global worker state (process pool and Ray workers) -----------------------------------
_WORKER: Worker | None = None
_WORKER_ID: str | None = None


def worker_for(session: str, runs: dict[str, RunWork], workers: int = 1) -> Worker:
    """This process's worker for ``session`` (a new one when the session changes), one of ``workers``."""
    global _WORKER, _WORKER_ID
    if _WORKER is None or _WORKER_ID != session:
        _WORKER, _WORKER_ID = Worker(runs, workers), session
    return _WORKER


def run_unit_list(session: str, runs: dict[str, RunWork], unit: Unit, workers: int = 1) -> list[EpisodeDone]:
    """A whole unit's results (what a Ray task returns), in one of ``workers`` processes on its machine."""
    return list(worker_for(session, runs, workers).run_unit(unit))


def make_units(pending: list[tuple[str, Any]], jobs: int) -> list[Unit]:
    """(run key, episode) pairs grouped by scene, each episode's runs together (in their order); the
    largest groups are halved (between two episodes where they can be) until there are at least 3
    units per job, then ordered largest first, and with more than one job the last ``jobs`` groups
    are handed out one (run, episode) a unit.

    An episode's runs start from the same pose and share their poses until their decisions part, so
    run one after the other in one worker their frames come from that worker's frame cache
    (:mod:`evaltool.frame_cache`); each episode is seeded on its own, so the order changes no
    result.

    Episodes differ in length (a row that runs to the step limit takes several times another's), so
    whichever group comes last can keep one worker busy while the others have nothing left. Single
    (run, episode) units at the end let every worker take the next one until the work runs out. A
    worker keeps each scene it has loaded, so this costs at most ``jobs`` extra scene loads per worker.
    """
    first: dict[str, int] = {}
    by_scene: dict[str, list[tuple[str, Any]]] = {}
    for key, ep in pending:
        first.setdefault(str(ep.episode_id), len(first))
        by_scene.setdefault(str(ep.scene_id), []).append((key, ep))
    groups = [(scene, sorted(items, key=lambda it: first[str(it[1].episode_id)])) for scene, items in by_scene.items()]
    while groups and len(groups) < 3 * jobs:
        groups.sort(key=lambda g: len(g[1]), reverse=True)
        scene, items = groups[0]
        if len(items) < 2:
            break
        half = _middle_boundary(items)
        groups[0:1] = [(scene, items[:half]), (scene, items[half:])]
    groups.sort(key=lambda g: (-len(g[1]), g[0]))
    if jobs > 1 and len(groups) > jobs:
        groups[-jobs:] = [(scene, [item]) for scene, items in groups[-jobs:] for item in items]
    return [Unit(i, scene, tuple(items)) for i, (scene, items) in enumerate(groups)]


def _middle_boundary(items: list[tuple[str, Any]]) -> int:
    """Where to halve ``items`` (two or more): the boundary between two episodes nearest the middle,
    or the middle when they are all one episode's."""
    ids = [str(ep.episode_id) for _, ep in items]
    cuts = [i for i in range(1, len(ids)) if ids[i] != ids[i - 1]]
    if not cuts:
        return len(ids) // 2
    return min(cuts, key=lambda i: (abs(2 * i - len(ids)), i))
