"""Per-decision cost of the geometric half of SparseNav on 10, 20 and 40 m maps at 5 cm with the
same explored area (issue 14: flat in map size; candidates and one A* plan within 2 ms on 20 m).

Timed (minimum of repeated runs): one map update from a 256x256 depth frame (back-projection, ray
free space, rasterisation and the derived layers: dilation, closing, inflation, updated in the
window the frame touched), candidate generation (frontier + local, default set) and one A* plan
of about 9 m, both with the navigable components relabelled as after a map update.
The scene: a square room of the map's side with a lattice of 0.4 m pillars every 2 m, of which a
9 m x 9 m square by the agent is explored (so frontiers exist); depth is analytic
(tests/geometry/synthetic.py).
"""

from __future__ import annotations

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
#: side (m) of the explored square, the same on every map size
EXPLORED = 9.0
K = CameraIntrinsics.from_hfov(90.0, 256, 256)


def scene(side: float):
    walls = box_walls(0.0, 0.0, side, side)
    for x in np.arange(2.0, side - 1.0, 2.0):
        for y in np.arange(2.0, side - 1.0, 2.0):
            walls.append((x - 0.2, y - 0.2, x + 0.2, y + 0.2))
    return walls


def median_ms(fn, repeat: int) -> float:
    """The minimum ms of ``repeat`` runs after a warm-up (the machine is shared: the minimum keeps
    other sessions' load out better than the median)."""
    fn()  # warm-up (caches, first-call costs)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return min(times)


def measure(side: float, repeat: int = 21) -> dict[str, float]:
    """Costs on a ``side`` x ``side`` m map of which a fixed EXPLORED x EXPLORED m square is explored."""
    walls = scene(side)
    frame = GridFrame.covering((-0.5, -0.5), (side + 0.5, side + 0.5), RHO)
    hits = walls_grid(walls, frame)
    explored = np.zeros(frame.shape, bool)
    base = 2.0 * round(side / 4)  # a pillar row near the middle: the same layout around the agent on every map
    rows, cols = frame.to_cell(np.array([[0.0, base - EXPLORED / 2], [EXPLORED, base + EXPLORED / 2]])).T
    explored[max(rows[0], 0):rows[1], max(cols[0], 0):cols[1]] = True
    hits &= explored  # B_t only where the agent has looked
    omap = ObstacleMap.from_grids(hits, explored, frame)
    agent = np.array([1.0, base + 1.0])  # between pillars, near the left wall, facing +X2
    T = camera_pose_habitat(plane_to_habitat(agent, CAMERA_HEIGHT), 0.0)
    depth = depth_image(walls, K, T)
    updated = ObstacleMap.from_grids(hits, explored, frame)  # a copy for the updates (they explore more)
    updated.integrate(depth, K, T, 0.0)
    updated.navigable  # noqa: B018 - the first whole-grid pass, outside the timing

    def update():
        updated.integrate(depth, K, T, 0.0)
        updated.navigable  # noqa: B018 - forces the derived layers, part of the update

    def fresh(fn):
        """``fn`` as a decision right after a map update sees it: components not yet labelled."""
        def run():
            omap._components = None
            return fn()
        return run

    out = {"cells": float(frame.shape[0] * frame.shape[1])}
    out["map update"] = median_ms(update, repeat)
    out["candidates"] = median_ms(fresh(lambda: generate_candidates(omap, agent, 0.0)), repeat)
    goal = np.array([EXPLORED - 1.0, base - 3.0])
    plan = plan_path(omap, agent, goal)
    assert plan.ok, plan.reason
    out["A* plan"] = median_ms(fresh(lambda: plan_path(omap, agent, goal)), repeat)
    out["path m"] = float(np.hypot(*np.diff(plan.plane, axis=0).T).sum())
    out["n candidates"] = float(len(generate_candidates(omap, agent, 0.0)))
    return out


def main() -> int:
    sides = (10.0, 20.0, 40.0)
    res = {s: measure(s) for s in sides}
    print(f"maps of 10 / 20 / 40 m at {RHO * 100:.0f} cm, a fixed {EXPLORED:.0f} m x {EXPLORED:.0f} m explored; depth 256x256; "
          "median ms (candidates and A* include labelling the components, as a decision after an update does)")
    print(f"{'operation':<14}" + "".join(f"{f'{s:.0f} m (ms)':>12}" for s in sides) + f"{'40/10':>8}{'goal':>9}")
    for key, goal in (("map update", ""), ("candidates", "<= 2 ms"), ("A* plan", "<= 2 ms")):
        print(f"{key:<14}" + "".join(f"{res[s][key]:>12.2f}" for s in sides) + f"{res[40.0][key] / res[10.0][key]:>8.2f}{goal:>9}")
    print("cells: " + " / ".join(f"{res[s]['cells']:.0f}" for s in sides) + "; A* path: "
          + " / ".join(f"{res[s]['path m']:.1f} m" for s in sides) + "; candidates: "
          + " / ".join(f"{res[s]['n candidates']:.0f}" for s in sides))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
