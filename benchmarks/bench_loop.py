"""The SparseNav loop per action beside the render of the same frame, and episodes/s beside a slow reference.

1. Per action (issue 14): ``sparsenav-oracle`` runs gen-r2r val_unseen episodes in this process with
   every component timed exclusively (a nested call's time counts for the nested component only):
   the map update (``ObstacleMap.integrate`` + derived layers + components), candidate generation
   at decisions, A* plans, the follower's steps, and the bare render of each frame
   (``Renderer.render``, what the simulator does per action). Printed: ms per action of each and
   the geometry's share as a ratio of the render (goal: map + candidates + A* + follower <= 0.5x);
   then the same with ``MapConfig.depth_stride=2`` (opt-in on R2R-CE's camera: a quarter of the
   pixels, another map, and sparse frames: the simulator casts only those rays between decisions),
   and on gen-rxr (640x480 depth; the automatic stride is 2 there) with sparse frames and with whole
   frames (``speed: {sparse_frames: false}``; the same run), so the render column shows what each costs. With
   sparse frames, the whole frame of each sparse frame's pose is rendered beside it (timed apart, not
   part of the loop), and the loop is printed as a ratio of that render too: the bare render of the
   same frame, measured in the same run.
2. Scene start: ``Scenes.get`` for a scene's first episode with the scene cache warm, beside loading the
   mesh, ray casting the navigable map and solving the goal field directly (issue 14: within 0.3 s).
3. Episodes/s of ``evaltool run --policy sparsenav-oracle`` beside the same run of the algorithms
   of commit :data:`REFERENCE` (extracted with ``git archive``, the slow reference), alternated in
   one run so both see the same machine load; their predictions.json must be byte-identical. Each
   tree runs ``RUN_EPISODES`` episodes and 1: the rate of the whole process, and the rate past the
   process's start ((N - 1) episodes over the difference of the two walls: imports, the dataset and the
   first scene cancel), which is what a whole split (120 episodes) runs at. Each worker's peak RSS
   (``os.wait4``) is printed beside it. Both trees' bytecode is compiled before (``compileall``), as
   an installed package's is, so neither pays compiling its sources in every process.

``LOOP_EPISODES`` / ``RUN_EPISODES`` set the episode counts (the machine is shared: small counts);
``LOOP_REPEATS`` (3) how often the default per-action measurement runs (its median ratio is printed).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the commit whose algorithms are the slow reference (before issue 14)
REFERENCE = "1222400"
LOOP_EPISODES = int(os.environ.get("LOOP_EPISODES", "4"))
RUN_EPISODES = int(os.environ.get("RUN_EPISODES", "12"))
#: runs of the default per-action measurement (the median ratio is printed)
LOOP_REPEATS = max(1, int(os.environ.get("LOOP_REPEATS", "3")))


class ExclusiveTimer:
    """Wraps functions so each call's time, minus the time of wrapped calls inside it, adds to its component."""

    def __init__(self):
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[float] = []

    def wrap(self, owner, attr: str, component: str) -> None:
        fn = getattr(owner, attr)

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                nested = self._stack.pop()
                self.total[component] += dt - nested
                self.calls[component] += 1
                if self._stack:
                    self._stack[-1] += dt

        setattr(owner, attr, timed)


COMPONENTS = (("map: depth", "ObstacleMap.integrate"), ("map: layers", "derived layers + components"),
              ("candidates", "generate_candidates"), ("A*", "plan_path"), ("follower", "PathFollower.step"),
              ("render", "Renderer.render"))


def per_action(depth_stride: int | None = None, benchmark: str = "gen-r2r", sparse_frames: bool = True) -> None:
    import dataclasses

    from evaltool.agent import sparsenav
    from evaltool.geometry import candidates, follower, obstacle_map
    from evaltool.runs.config import RunConfig
    from evaltool.runs.runner import run_benchmark
    from evaltool.runs.speed import SpeedConfig
    from evaltool.sim import render

    saved = {(owner, attr): getattr(owner, attr) for owner, attr in (
        (obstacle_map.ObstacleMap, "integrate"), (obstacle_map.ObstacleMap, "_derived"), (obstacle_map.ObstacleMap, "components"),
        (candidates, "generate_candidates"), (follower, "plan_path"), (follower.PathFollower, "step"), (render.Renderer, "render"),
        (sparsenav.SparseNavPolicy, "map_config"))}
    timer = ExclusiveTimer()
    timer.wrap(obstacle_map.ObstacleMap, "integrate", "map: depth")
    timer.wrap(obstacle_map.ObstacleMap, "_derived", "map: layers")
    timer.wrap(obstacle_map.ObstacleMap, "components", "map: layers")
    timer.wrap(candidates, "generate_candidates", "candidates")
    timer.wrap(follower, "plan_path", "A*")
    timer.wrap(follower.PathFollower, "step", "follower")
    timer.wrap(render.Renderer, "render", "render")
    if sparse_frames:  # beside each sparse frame, the whole frame of the same pose (timed apart, not in the loop)
        timed_render = render.Renderer.render

        def with_whole_frame(self, intrinsics, T, min_depth=0.0, max_depth=10.0, **kw):
            out = timed_render(self, intrinsics, T, min_depth, max_depth, **kw)
            if kw.get("stride", 1) > 1 or kw.get("row_start", 0) > 0:
                t0 = time.perf_counter()
                saved[(render.Renderer, "render")](self, intrinsics, T, min_depth, max_depth, with_rgb=False)
                dt = time.perf_counter() - t0
                timer.total["whole frame"] += dt
                timer.calls["whole frame"] += 1
                if timer._stack:  # not the caller's time either
                    timer._stack[-1] += dt
            return out

        render.Renderer.render = with_whole_frame
    if depth_stride is not None:
        base = saved[(sparsenav.SparseNavPolicy, "map_config")]
        sparsenav.SparseNavPolicy.map_config = lambda self, preset: dataclasses.replace(base(self, preset), depth_stride=depth_stride)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = run_benchmark(RunConfig(benchmark=benchmark, policy="sparsenav-oracle", limit=LOOP_EPISODES,
                                          out=str(Path(tmp) / "run"), overwrite=True,
                                          speed=SpeedConfig(sparse_frames=sparse_frames)))
            wall = time.perf_counter() - t0
            steps = sum(json.loads(line)["steps"] for line in (Path(tmp) / "run" / "per_episode.jsonl").read_text().splitlines())
    finally:
        for (owner, attr), fn in saved.items():
            setattr(owner, attr, fn)
    frames = timer.calls["render"]
    label = "automatic depth stride (default)" if depth_stride is None else f"depth_stride={depth_stride} (opt-in; changes the map)"
    label += ", sparse frames" if sparse_frames else ", whole frames"
    print(f"\nsparsenav-oracle, {benchmark} val_unseen, first {res.completed} episodes, {label}: {steps:.0f} actions, "
          f"{frames} frames rendered, {wall:.1f} s wall, SR {res.summary.metrics['sr']:.3f} SPL {res.summary.metrics['spl']:.3f}")
    print(f"  {'component':<13}{'calls':>7}{'ms / action':>13}{'x render':>10}")
    render_ms = 1e3 * timer.total["render"] / steps
    geometry = 0.0
    for comp, _ in COMPONENTS:
        ms = 1e3 * timer.total[comp] / steps
        if comp != "render":
            geometry += ms
        print(f"  {comp:<13}{timer.calls[comp]:>7}{ms:>13.2f}{ms / render_ms:>10.2f}")
    print(f"  {'loop total':<13}{'':>7}{geometry:>13.2f}{geometry / render_ms:>10.2f}   (goal <= 0.50x the render)")
    ratio = None
    if timer.calls["whole frame"]:
        whole_ms = 1e3 * timer.total["whole frame"] / steps
        ratio = geometry / whole_ms
        print(f"  beside it, the whole frame of each sparse frame's pose (depth and ids, timed apart): {whole_ms:.2f} ms per "
              f"action ({timer.calls['whole frame']} frames); the loop is {ratio:.2f}x that render")
    return ratio


def run_measured(cmd: list[str], cwd: Path, env: dict) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one child process (its own rusage, from ``os.wait4``)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status):
        raise RuntimeError(f"{' '.join(cmd[:6])} failed: {proc.stderr.read().decode()[-800:]}")
    return wall, usage.ru_maxrss / 1024.0  # KiB on Linux


def scene_start() -> None:
    """Seconds from ``Scenes.get`` being called for a scene's first episode to it returning: the cache warm
    (this tree) beside the direct path (load the mesh with trimesh, ray cast the map, solve the goal field)."""
    import numpy as np
    import open3d  # noqa: F401 - per-process imports, paid once whatever the cache
    import scipy.ndimage  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401

    from evaltool.datasets.builder import build_datasets
    from evaltool.paths import datasets_root
    from evaltool.runs.runner import Scenes
    from evaltool.scenes.resolve import open_scene
    from evaltool.sim.env import SimEnv
    from evaltool.sim.navigable import compute_navigable_map
    from evaltool.sim.presets import get_preset
    from evaltool.sim.render import Renderer

    root = datasets_root()  # $EVALTOOL_DATASETS (the Makefile: the checkout's datasets/build), else the user cache
    (build,) = build_datasets(benchmark="gen-r2r", split="val_unseen", out_root=root)
    from evaltool.io.vlnce import attach_gt, read_episodes, read_gt

    eps = attach_gt(read_episodes(build.episodes_path), read_gt(build.gt_path), gt_path=build.gt_path)
    first: dict = {}
    for e in eps:
        first.setdefault(e.scene_id, e)
    preset = get_preset("r2r")
    Scenes(root, preset).get(next(iter(first.values())))  # fills the cache for the first scene, warms imports
    warm, cold = [], []
    for e in list(first.values())[:5]:
        Scenes(root, preset).get(e)  # make sure this scene is cached
        t0 = time.perf_counter()
        scene, navmap, renderer = Scenes(root, preset).get(e)
        SimEnv(scene, e, preset, navmap=navmap, renderer=renderer).distance_to_goal([e.start_position])
        warm.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        scene = open_scene(e.scene_id, root)
        renderer = Renderer(scene)
        navmap = compute_navigable_map(scene, preset.agent_radius, preset.agent_height, start=np.asarray(e.start_position))
        SimEnv(scene, e, preset, navmap=navmap, renderer=renderer).distance_to_goal([e.start_position])
        cold.append(time.perf_counter() - t0)
    print(f"\nscene start (first episode of a scene, to its first distance query; {len(warm)} scenes, per-process imports done):")
    print(f"  cached:  median {np.median(warm):.3f} s, max {max(warm):.3f} s   (goal <= 0.3 s)")
    print(f"  direct:  median {np.median(cold):.3f} s, max {max(cold):.3f} s   (mesh parse, map ray casting, Dijkstra)")


def _export_reference(dest: Path) -> bool:
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", REFERENCE, "evaltool", "datasets"], check=True,
                                 capture_output=True).stdout
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        print(f"(reference commit {REFERENCE} not available: {exc}; episodes/s comparison skipped)")
        return False
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return True


def episodes_per_second() -> None:
    from evaltool.datasets.builder import build_datasets
    from evaltool.paths import datasets_root

    root = datasets_root()
    build_datasets(benchmark="gen-r2r", split="val_unseen", out_root=root)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref_tree = tmp / "reference"
        ref_tree.mkdir()
        if not _export_reference(ref_tree):
            return
        # each tree with its own manifests and build (the reference keeps its manifests in datasets/; the
        # val_unseen episodes of both builds are byte-identical, the build reports are not)
        configs = {"this tree": tmp / "run.yaml", f"reference {REFERENCE}": tmp / "run-reference.yaml"}
        configs["this tree"].write_text(f"datasets_root: {root}\n")
        configs[f"reference {REFERENCE}"].write_text(f"datasets_root: {tmp / 'reference-build'}\nmanifest_dir: {ref_tree / 'datasets'}\n")
        runs = {"this tree": ROOT, f"reference {REFERENCE}": ref_tree}
        # both trees' bytecode compiled first, as an installed package's is: with PYTHONDONTWRITEBYTECODE
        # set (this machine's environment), every process would compile the sources again (0.2 s each)
        for tree in runs.values():
            subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "evaltool")], check=True,
                           stdout=subprocess.DEVNULL)
        best: dict[tuple[str, int], float] = {}
        peak: dict[str, float] = {}
        sizes = (1, RUN_EPISODES)
        for rep in range(2):  # alternate, keep the faster of each (the machine is shared)
            for label, tree in runs.items():
                for n in sizes:
                    out = tmp / f"{label.split()[0]}-{rep}-{n}"
                    cmd = [sys.executable, "-m", "evaltool", "run", "--policy", "sparsenav-oracle", "--limit", str(n),
                           "--config", str(configs[label]), "--out", str(out), "--overwrite", "--quiet"]
                    env = {**os.environ, "PYTHONPATH": str(tree)}
                    wall, rss_mb = run_measured(cmd, tmp, env)
                    best[label, n] = min(best.get((label, n), float("inf")), wall)
                    peak[label] = max(peak.get(label, 0.0), rss_mb)
        same = all((tmp / f"this-0-{n}" / "predictions.json").read_bytes()
                   == (tmp / f"reference-0-{n}" / "predictions.json").read_bytes() for n in sizes)
        shutil.rmtree(ref_tree)
    n = RUN_EPISODES
    print(f"\nevaltool run --policy sparsenav-oracle (gen-r2r val_unseen, {n} episodes and 1, whole process, best of 2 each;"
          " the scene cache is warm after the first run):")
    whole, steady = {}, {}
    for label in runs:
        t1, tn = best[label, 1], best[label, n]
        whole[label] = n / tn
        # the rate past the process's start (imports, dataset, first scene): what a whole split runs at
        steady[label] = (n - 1) / max(tn - t1, 1e-9)
        print(f"  {label + ':':<22}{whole[label]:6.2f} episodes/s whole process ({tn:.1f} s), {steady[label]:5.2f} past the "
              f"start ({t1:.1f} s for 1 episode), worker peak RSS {peak[label]:.0f} MB")
    (ours, ref) = runs
    print(f"  speed-up {whole[ours] / whole[ref]:.2f}x whole process, {steady[ours] / steady[ref]:.2f}x past the start "
          f"(goal >= 3x); predictions.json byte-identical: {same}")

if __name__ == "__main__":
    # the default configuration (the goal's) several times: on a shared machine one run's ratio
    # swings by +-0.05 (the map update is bound by memory, the render by compute)
    ratios = [per_action() for _ in range(LOOP_REPEATS)]
    print(f"\nthe loop / the whole frame of the same pose (gen-r2r, default), {len(ratios)} runs: "
          f"{', '.join(f'{r:.2f}x' for r in ratios)}; median {sorted(ratios)[len(ratios) // 2]:.2f}x (goal <= 0.50x)")
    per_action(depth_stride=2)
    per_action(benchmark="gen-rxr")
    per_action(benchmark="gen-rxr", sparse_frames=False)
    scene_start()
    if "--no-reference" not in sys.argv:
        episodes_per_second()
