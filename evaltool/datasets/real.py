"""Real benchmarks: VLN-CE episode files (R2R-CE, RxR-CE) run on the user's own scans.

``evaltool run --benchmark r2r-ce --split val_unseen --scenes-dir DIR`` reads
``<episodes dir>/<split>/<split>.json.gz`` and ``<split>_gt.json.gz`` (RxR-CE:
``<split>_guide.json.gz`` / ``<split>_guide_gt.json.gz``), the layout of the VLN-CE release; the
episodes dir is ``RunConfig.episodes_dir`` or, by default, ``r2r_ce`` / ``rxr_ce`` under
``$EVALTOOL_SHARED_DATA`` (else ``../shared/data`` beside the checkout). Scenes come from the scans
root ``DIR`` through :func:`evaltool.scenes.resolve.resolve_scene_path` (habitat's layout
``DIR/mp3d/<scan>/<scan>.glb`` or ``DIR/<scan>/...``; the semantic ``_semantic.ply`` + ``.house`` are
what is loaded, :mod:`evaltool.scenes.real`).

Episodes whose scan is missing are skipped, not failed: :class:`RealSource` lists them (by scan)
for the manifest. :func:`navmap_coverage` reports the share of episode starts and goals that land
on our navigable map (a wrong up-axis transform shows as ~0 %). Distances to goal are geodesics on
that map, not on habitat's navmesh (a ``.navmesh`` is never read).
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode
from evaltool.errors import ConfigError, EvaltoolError, SceneError
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
from evaltool.scenes.lookup import RELEVANCE_CAVEAT
from evaltool.scenes.real import navmesh_note
from evaltool.scenes.resolve import open_scene, resolve_scene_path
from evaltool.sim.navigable import NavigableConfig, compute_navigable_map, floor_of


@dataclass(frozen=True)
class RealBenchmark:
    """A VLN-CE dataset whose scenes the user provides.

    Attributes:
        name: the ``--benchmark`` name.
        preset: simulator preset (``evaltool.sim.presets``).
        episodes_name: episode file name pattern under ``<dir>/<split>/`` (``{split}`` is replaced).
        gt_name: ground-truth file name pattern.
        default_dir: folder of the dataset under the shared data.
    """

    name: str
    preset: str
    episodes_name: str
    gt_name: str
    default_dir: str


REAL_BENCHMARKS: dict[str, RealBenchmark] = {
    "r2r-ce": RealBenchmark("r2r-ce", "r2r", "{split}.json.gz", "{split}_gt.json.gz", "r2r_ce"),
    "rxr-ce": RealBenchmark("rxr-ce", "rxr", "{split}_guide.json.gz", "{split}_guide_gt.json.gz", "rxr_ce"),
}


def is_real_benchmark(name: str) -> bool:
    return name in REAL_BENCHMARKS


def default_episodes_dir(bench: RealBenchmark) -> Path:
    """``$EVALTOOL_SHARED_DATA/<dir>``, else ``../shared/data/<dir>`` beside the checkout."""
    env = os.environ.get("EVALTOOL_SHARED_DATA")
    base = Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data"
    return base / bench.default_dir


def scan_available(scene_id: str, roots) -> bool:
    """Whether the scene id resolves to a file under the roots (nothing is loaded)."""
    try:
        resolve_scene_path(scene_id, roots)
    except SceneError:
        return False
    return True


@dataclass
class RealSource:
    """A real benchmark split: its episodes (with gt) and which of them have their scan.

    ``episodes_path``, ``gt_path`` and ``report`` mirror :class:`~evaltool.datasets.builder.SplitBuild`
    so the runner writes the same manifest fields.
    """

    benchmark: str
    split: str
    episodes_path: Path
    gt_path: Path
    scenes_root: Path
    episodes: list[Episode]
    available: list[Episode]
    missing: dict[str, list[str]] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)

    def select(self, episode_ids: tuple[str, ...] = (), limit: int | None = None) -> list[Episode]:
        """The episodes to run: the given ids (in split order) or all, those with a scan, then ``limit``.

        Raises:
            ConfigError: an id the split does not hold; no selected episode has its scan.
        """
        pool = self.episodes
        if episode_ids:
            known = {e.episode_id for e in self.episodes}
            unknown = [i for i in episode_ids if i not in known]
            if unknown:
                raise ConfigError(f"unknown episode ids {', '.join(unknown[:5])} in split {self.split}",
                                  path=self.episodes_path)
            wanted = set(episode_ids)
            pool = [e for e in self.episodes if e.episode_id in wanted]
        have = {e.episode_id for e in self.available}
        chosen = [e for e in pool if e.episode_id in have]
        if not chosen:
            scans = sorted({e.scan for e in pool})
            shown = ", ".join(scans[:8]) + (" ..." if len(scans) > 8 else "")
            raise ConfigError(
                f"none of the {len(pool)} selected episodes has its scan under the scenes dir ({len(scans)} scans "
                f"needed: {shown}; expected <dir>/mp3d/<scan>/<scan>_semantic.ply or <dir>/<scan>/<scan>.glb)",
                path=self.scenes_root,
            )
        return chosen[:limit] if limit is not None else chosen

    def skipped_in(self, episode_ids: tuple[str, ...] = ()) -> dict[str, list[str]]:
        """Scan -> skipped episode ids among the selection (all when no ids are given)."""
        if not episode_ids:
            return self.missing
        wanted = set(episode_ids)
        out = {scan: [e for e in ids if e in wanted] for scan, ids in self.missing.items()}
        return {k: v for k, v in out.items() if v}


def open_real_benchmark(benchmark: str, split: str, scenes_dir: str | Path | None,
                        episodes_dir: str | Path | None = None) -> RealSource:
    """Read a real benchmark's split and check which scans are under ``scenes_dir``.

    Raises:
        ConfigError: no scenes dir, or it is not a directory; episode/gt files missing.
        DataError: malformed episode or gt files (from :mod:`evaltool.io.vlnce`).
    """
    bench = REAL_BENCHMARKS[benchmark]
    if not scenes_dir:
        raise ConfigError(f"benchmark {benchmark} runs on your scans: give --scenes-dir DIR (habitat's "
                          "scene_datasets folder, or its mp3d/ folder)")
    root = Path(scenes_dir)
    if not root.is_dir():
        raise ConfigError("scenes dir is not a directory", path=root)
    base = Path(episodes_dir) if episodes_dir else default_episodes_dir(bench)
    ep_path = base / split / bench.episodes_name.format(split=split)
    gt_path = base / split / bench.gt_name.format(split=split)
    for p, what in ((ep_path, "episode file"), (gt_path, "ground-truth file")):
        if not p.is_file():
            raise ConfigError(f"{benchmark} {what} not found (give --episodes-dir, the folder holding "
                              f"<split>/{p.name})", path=p)
    episodes = attach_gt(read_episodes(ep_path), read_gt(gt_path), gt_path=gt_path)
    seen: dict[str, bool] = {}
    for e in episodes:
        if e.scene_id not in seen:
            seen[e.scene_id] = scan_available(e.scene_id, root)
    available = [e for e in episodes if seen[e.scene_id]]
    missing: dict[str, list[str]] = {}
    for e in episodes:
        if not seen[e.scene_id]:
            missing.setdefault(e.scan, []).append(e.episode_id)
    report = {"preset": bench.preset, "manifest_hash": None, "cache_key": None, "source": "vlnce-files"}
    return RealSource(benchmark, split, ep_path, gt_path, root, episodes, available, missing, report)


def navmap_coverage(episodes: list[Episode], roots, preset) -> dict[str, Any]:
    """Share of starts and goals on the navigable map of the preset's body, overall and per scan.

    ``starts_on_map``/``goals_on_map``: the point's cell is navigable on its floor's map;
    ``goals_reachable``: the goal lies in the start's connected component. A scan that cannot be
    loaded is listed under ``errors`` (its episodes then fail at run time with the same line).
    """
    cfg = NavigableConfig(agent_radius=preset.agent_radius, agent_height=preset.agent_height)
    totals: Counter = Counter()
    per_scan: dict[str, Counter] = {}
    errors: dict[str, str] = {}
    by_scene: dict[str, list[Episode]] = {}
    for e in episodes:
        by_scene.setdefault(e.scene_id, []).append(e)
    for scene_id, eps in by_scene.items():
        scan = eps[0].scan
        try:
            scene = open_scene(scene_id, roots)
        except EvaltoolError as exc:
            errors[scan] = exc.format()
            continue
        maps: dict[float, Any] = {}

        def on_map(p, scene=scene, maps=maps):
            try:
                f = floor_of(scene, p, cfg)
            except EvaltoolError:
                return None
            if f not in maps:
                maps[f] = compute_navigable_map(scene, start=p, connected=False, config=cfg)
            return maps[f]

        c = per_scan.setdefault(scan, Counter())
        for e in eps:
            start = np.asarray(e.start_position, dtype=float)
            goal = np.asarray(e.goal_positions[0], dtype=float)
            m_start, m_goal = on_map(start), on_map(goal)
            s_ok = m_start is not None and bool(m_start.is_navigable(start))
            g_ok = m_goal is not None and bool(m_goal.is_navigable(goal))
            reach = False
            if s_ok and m_goal is m_start:
                reach = bool(m_start.component_map(start).is_navigable(goal))
            c.update({"episodes": 1, "starts_on_map": int(s_ok), "goals_on_map": int(g_ok), "goals_reachable": int(reach)})
        totals.update(c)

    def shares(c: Counter) -> dict[str, Any]:
        n = c["episodes"]
        return {"episodes": n, **{k: (round(c[k] / n, 4) if n else None) for k in
                                  ("starts_on_map", "goals_on_map", "goals_reachable")}}

    return {"overall": shares(totals), "per_scan": {k: shares(v) for k, v in sorted(per_scan.items())},
            "errors": errors}


DISTANCE_NOTE = ("distance to goal: geodesic on evaltool's navigable map of the scan (ray-cast grid, "
                 "agent radius/height of the preset), which differs from habitat's navmesh geodesic")


def real_manifest_entry(source: RealSource, episodes: list[Episode], episode_ids: tuple[str, ...], preset) -> dict[str, Any]:
    """The manifest's ``real_scenes`` block: skipped episodes by scan, map coverage, notes for the summary."""
    skipped = source.skipped_in(episode_ids)
    n_skipped = sum(len(v) for v in skipped.values())
    coverage = navmap_coverage(episodes, source.scenes_root, preset)
    navmesh = {}
    for scene_id in dict.fromkeys(e.scene_id for e in episodes):
        note = navmesh_note(resolve_scene_path(scene_id, source.scenes_root))
        if note:
            navmesh[scene_id] = note
    notes = []
    if n_skipped:
        shown = ", ".join(f"{scan} ({len(ids)})" for scan, ids in sorted(skipped.items())[:8])
        notes.append(f"{n_skipped} episodes skipped: their scans are not under {source.scenes_root}: {shown}"
                     + (" ..." if len(skipped) > 8 else ""))
    ov = coverage["overall"]
    if ov["episodes"]:
        notes.append(f"navigable-map coverage of {ov['episodes']} episodes: starts {ov['starts_on_map']:.1%}, "
                     f"goals {ov['goals_on_map']:.1%} on the map, goals reachable from the start {ov['goals_reachable']:.1%}")
    for scan, err in coverage["errors"].items():
        notes.append(f"scan {scan} could not be loaded: {err}")
    notes.append(DISTANCE_NOTE + (f"; {len(navmesh)} scans have a .navmesh, not read" if navmesh else ""))
    return {
        "scenes_dir": str(source.scenes_root),
        "episodes_in_split": len(source.episodes),
        "episodes_with_scan": len(source.available),
        "skipped": {"count": n_skipped, "by_scan": skipped},
        "coverage": coverage,
        "navmesh": navmesh,
        "distance": DISTANCE_NOTE,
        "relevance": RELEVANCE_CAVEAT,
        "notes": notes,
    }
