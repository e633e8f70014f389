"""Perception costs: (1) back-projection + outlier rejection + memory update of one 640x480 mask,
beside rendering that frame (depth + instance ids, the RxR-CE camera) in the same process, alternated;
(2) the ``rules`` instruction manager's throughput on every real R2R-CE instruction.

The mask is the largest object in view of a generated apartment (seed 0), seen from its navigable
centre; the memory already holds 20 entries, so the update includes matching. Times are medians of
alternated repeats; the ratio is the number to read (the machine is shared).
"""

from __future__ import annotations

import gzip
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaltool.data.observation import CameraIntrinsics  # noqa: E402
from evaltool.data.pose import camera_pose_habitat  # noqa: E402
from evaltool.perception.instructions import INSTRUCTION_MANAGERS  # noqa: E402
from evaltool.perception.memory import Cluster, LandmarkMemory  # noqa: E402

SHARED = Path(os.environ.get("EVALTOOL_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
K = CameraIntrinsics.from_hfov(79.0, 640, 480)


def _ms(fn) -> float:
    t = time.perf_counter()
    fn()
    return 1000.0 * (time.perf_counter() - t)


def bench_grounding(repeats: int = 15) -> None:
    from evaltool.scenes.generator import generate_scene
    from evaltool.sim.navigable import compute_navigable_map
    from evaltool.sim.render import Renderer

    scene = generate_scene(0)
    renderer = Renderer(scene)
    navmap = compute_navigable_map(scene, caster=renderer.caster)
    centre = navmap.snap(navmap.cell_centers(np.argwhere(navmap.grid).mean(axis=0)))
    eye = centre + np.array([0.0, 0.88, 0.0])
    best = None
    for h in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        T = camera_pose_habitat(eye, h)
        depth, ids, _ = renderer.render(K, T, 0.5, 5.0, with_rgb=False)
        vals, counts = np.unique(ids[ids >= 0], return_counts=True)
        if len(vals) and (best is None or counts.max() > best[0]):
            best = (int(counts.max()), T, depth, ids == vals[np.argmax(counts)])
    px, T, depth, mask = best

    def ground():
        mem = LandmarkMemory()
        for i in range(20):
            mem.add("chair" if i % 2 else "table", Cluster(np.array([i * 2.0, 0.5, 0.0]), np.ones(3), 50, 50), 0)
        c = mem.cluster(mask, depth, K, T, 0.5, 5.0)
        mem.add("table", c, 1)

    def render():
        renderer.render(K, T, 0.5, 5.0, with_rgb=False)

    g_times, r_times = [], []
    for _ in range(repeats):
        g_times.append(_ms(ground))
        r_times.append(_ms(render))
    g, r = statistics.median(g_times), statistics.median(r_times)
    ratio = statistics.median(a / b for a, b in zip(g_times, r_times, strict=True))
    print(f"one 640x480 mask ({px} px): back-projection + outlier rejection + memory update {g:.2f} ms; "
          f"rendering that frame (depth + instance ids) {r:.2f} ms; ratio {ratio:.2f} (goal < 1)")


def bench_rules() -> None:
    root = SHARED / "r2r_ce"
    if not root.is_dir():
        print(f"(R2R-CE not found at {root}; rules throughput skipped)")
        return
    texts = []
    for split in ("val_seen", "val_unseen"):
        with gzip.open(root / split / f"{split}.json.gz", "rt") as f:
            texts += [e["instruction"]["instruction_text"] for e in json.load(f)["episodes"]]
    m = INSTRUCTION_MANAGERS.get("rules")()
    words = sum(len(t.split()) for t in texts)
    runs = []
    for _ in range(3):
        t = time.perf_counter()
        goals = sum(len(m.decompose(x)) for x in texts)
        runs.append(time.perf_counter() - t)
    s = statistics.median(runs)
    print(f"rules manager on {len(texts)} real R2R-CE instructions ({words} words, {goals} sub-goals): "
          f"{s:.2f} s, {len(texts) / s:.0f} instructions/s, {1000 * s / len(texts):.2f} ms each")


if __name__ == "__main__":
    bench_grounding()
    bench_rules()
