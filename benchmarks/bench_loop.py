"""The SparseNav loop per action beside the render of the same frame, and episodes/s beside a slow reference.

1. Per action (issue 14): ``sparsenav-oracle`` runs gen-r2r val_unseen episodes in this process with
   every component timed exclusively (a nested call's time counts for the nested component only):
   the map update (``ObstacleMap.integrate`` + derived layers + components), candidate generation
   at decisions, A* plans, the follower's steps, and the bare render of each frame
   (``Renderer.render``, what the simulator does per action). Printed: ms per action of each and
   the geometry's share as a ratio of the render (goal: map + candidates + A* + follower <= 0.5x).
2. Episodes/s of ``evaltool run --policy sparsenav-oracle`` beside the same run of the algorithms
   of commit :data:`REFERENCE` (extracted with ``git archive``, the slow reference), alternated in
   one run so both see the same machine load; their predictions.json must be byte-identical.

``LOOP_EPISODES`` / ``RUN_EPISODES`` set the episode counts (the machine is shared: small counts).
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
RUN_EPISODES = int(os.environ.get("RUN_EPISODES", "6"))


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


def per_action() -> None:
    from evaltool.geometry import candidates, follower, obstacle_map
    from evaltool.runs.config import RunConfig
    from evaltool.runs.runner import run_benchmark
    from evaltool.sim import render

    timer = ExclusiveTimer()
    timer.wrap(obstacle_map.ObstacleMap, "integrate", "map update")
    timer.wrap(obstacle_map.ObstacleMap, "_derived", "map update")
    timer.wrap(obstacle_map.ObstacleMap, "components", "map update")
    timer.wrap(candidates, "generate_candidates", "candidates")
    timer.wrap(follower, "plan_path", "A*")
    timer.wrap(follower.PathFollower, "step", "follower")
    timer.wrap(render.Renderer, "render", "render")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_benchmark(RunConfig(policy="sparsenav-oracle", limit=LOOP_EPISODES, out=str(Path(tmp) / "run"), overwrite=True))
        wall = time.perf_counter() - t0
        steps = sum(json.loads(line)["steps"] for line in (Path(tmp) / "run" / "per_episode.jsonl").read_text().splitlines())
    frames = timer.calls["render"]
    print(f"sparsenav-oracle, gen-r2r val_unseen, first {res.completed} episodes: {steps} actions, {frames} frames rendered, "
          f"{wall:.1f} s wall")
    print(f"  {'component':<12}{'calls':>7}{'ms / action':>13}{'x render':>10}")
    render_ms = 1e3 * timer.total["render"] / steps
    geometry = 0.0
    for comp in ("map update", "candidates", "A*", "follower", "render"):
        ms = 1e3 * timer.total[comp] / steps
        if comp != "render":
            geometry += ms
        print(f"  {comp:<12}{timer.calls[comp]:>7}{ms:>13.2f}{ms / render_ms:>10.2f}")
    print(f"  {'loop total':<12}{'':>7}{geometry:>13.2f}{geometry / render_ms:>10.2f}   (goal <= 0.50x the render)")


def _export_reference(dest: Path) -> bool:
    try:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", REFERENCE, "evaltool"], check=True, capture_output=True).stdout
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        print(f"(reference commit {REFERENCE} not available: {exc}; episodes/s comparison skipped)")
        return False
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return True


def episodes_per_second() -> None:
    from evaltool.datasets.builder import build_datasets

    build_datasets(benchmark="gen-r2r", split="val_unseen", manifest_dir=ROOT / "datasets", out_root=ROOT / "datasets" / "build")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref_tree = tmp / "reference"
        ref_tree.mkdir()
        if not _export_reference(ref_tree):
            return
        config = tmp / "run.yaml"
        config.write_text(f"datasets_root: {ROOT / 'datasets' / 'build'}\nmanifest_dir: {ROOT / 'datasets'}\n")
        runs = {"this tree": ROOT, f"reference {REFERENCE}": ref_tree}
        best: dict[str, float] = {}
        for rep in range(2):  # alternate, keep the faster of each (the machine is shared)
            for label, tree in runs.items():
                out = tmp / f"{label.split()[0]}-{rep}"
                cmd = [sys.executable, "-m", "evaltool", "run", "--policy", "sparsenav-oracle", "--limit", str(RUN_EPISODES),
                       "--config", str(config), "--out", str(out), "--overwrite", "--quiet"]
                env = {**os.environ, "PYTHONPATH": str(tree)}
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True, cwd=tmp, env=env)
                best[label] = min(best.get(label, float("inf")), time.perf_counter() - t0)
        same = (tmp / "this-0" / "predictions.json").read_bytes() == (tmp / "reference-0" / "predictions.json").read_bytes()
        shutil.rmtree(ref_tree)
    (ours, ref) = best.values()
    print(f"\nevaltool run --policy sparsenav-oracle --limit {RUN_EPISODES} (gen-r2r val_unseen, whole process, best of 2):")
    print(f"  this tree:            {RUN_EPISODES / ours:6.2f} episodes/s ({ours:.1f} s)")
    print(f"  reference {REFERENCE}:    {RUN_EPISODES / ref:6.2f} episodes/s ({ref:.1f} s)")
    print(f"  speed-up {ref / ours:.2f}x (goal >= 3x); predictions.json byte-identical: {same}")


if __name__ == "__main__":
    per_action()
    if "--no-reference" not in sys.argv:
        episodes_per_second()
