"""Per-decision cost of the geometric half of SparseNav on a 20 m x 20 m map at 5 cm, beside the
same operations on a 10 m x 10 m map (the plain reference: how cost grows with map size).

Timed (median of repeated runs): one map update from a 256x256 depth frame (back-projection, ray
free space, rasterisation and the derived layers: dilation, closing, inflation), candidate
generation (frontier + local, default set), and one A* plan across the map (and the same plan without the pillars: the pillars make A* search
pockets behind each one, so its cost follows the layout more than the grid size).
The scene: a square room of the map's side with a lattice of 0.4 m pillars every 2 m, explored
over 70 % of its length (so frontiers exist); depth is analytic (tests/geometry/synthetic.py).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaltool.data.observation import CameraIntrinsics  # noqa: E402
from evaltool.data.pose import camera_pose_habitat, plane_to_habitat  # noqa: E402
from evaltool.geometry.candidates import generate_candidates  # noqa: E402
from evaltool.geometry.follower import plan_path  # noqa: E402
from evaltool.geometry.grid import GridFrame  # noqa: E402
from evaltool.geometry.obstacle_map import ObstacleMap  # noqa: E402
from tests.geometry.synthetic import CAMERA_HEIGHT, box_walls, depth_image, walls_grid  # noqa: E402

RHO = 0.05
K = CameraIntrinsics.from_hfov(90.0, 256, 256)


def scene(side: float):
    walls = box_walls(0.0, 0.0, side, side)
    for x in np.arange(2.0, side - 1.0, 2.0):
        for y in np.arange(2.0, side - 1.0, 2.0):
            walls.append((x - 0.2, y - 0.2, x + 0.2, y + 0.2))
    return walls


def median_ms(fn, repeat: int) -> float:
    fn()  # warm-up (caches, first-call costs)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def measure(side: float, repeat: int = 21) -> dict[str, float]:
    walls = scene(side)
    frame = GridFrame.covering((-0.5, -0.5), (side + 0.5, side + 0.5), RHO)
    hits = walls_grid(walls, frame)
    explored = np.zeros(frame.shape, bool)
    explored[:, : int(0.7 * frame.shape[1])] = True
    omap = ObstacleMap.from_grids(hits, explored, frame)
    agent = np.array([1.0, side / 2 + 1.0])  # between pillars, near the left wall, facing +X2
    T = camera_pose_habitat(plane_to_habitat(agent, CAMERA_HEIGHT), 0.0)
    depth = depth_image(walls, K, T)

    def update():
        omap.integrate(depth, K, T, 0.0)
        omap.navigable  # noqa: B018 - forces the derived layers, part of the update

    out = {"cells": float(frame.shape[0] * frame.shape[1])}
    out["map update"] = median_ms(update, repeat)
    out["candidates"] = median_ms(lambda: generate_candidates(omap, agent, 0.0), repeat)
    goal = np.array([0.7 * side - 1.0, 1.0])
    plan = plan_path(omap, agent, goal)
    assert plan.ok, plan.reason
    out["A* plan"] = median_ms(lambda: plan_path(omap, agent, goal), repeat)
    out["path m"] = float(np.hypot(*np.diff(plan.plane, axis=0).T).sum())
    # the same plan in the same room without pillars: A* cost of the grid size alone
    empty = ObstacleMap.from_grids(walls_grid(walls[:4], frame), explored, frame)
    assert plan_path(empty, agent, goal).ok
    out["A* no pillars"] = median_ms(lambda: plan_path(empty, agent, goal), repeat)
    out["n candidates"] = float(len(generate_candidates(omap, agent, 0.0)))
    return out


def main() -> int:
    big, small = measure(20.0), measure(10.0)
    print(f"map {20.0:.0f} m x {20.0:.0f} m at {RHO * 100:.0f} cm ({big['cells']:.0f} cells) vs "
          f"reference {10.0:.0f} m x {10.0:.0f} m ({small['cells']:.0f} cells); depth 256x256")
    print(f"{'operation':<14}{'20 m (ms)':>12}{'10 m (ms)':>12}{'ratio':>8}")
    for key in ("map update", "candidates", "A* plan", "A* no pillars"):
        print(f"{key:<14}{big[key]:>12.2f}{small[key]:>12.2f}{big[key] / small[key]:>8.2f}")
    print(f"A* path length: {big['path m']:.1f} m vs {small['path m']:.1f} m; "
          f"candidates: {big['n candidates']:.0f} vs {small['n candidates']:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
