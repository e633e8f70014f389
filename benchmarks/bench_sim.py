"""Simulator costs: rendering overhead on top of open3d ray casting, and geodesic distance fields.

Rendering: ms per frame of depth + instance ids (``Renderer.render(..., with_rgb=False)``: ray
generation, ``cast_rays``, range clipping, face -> instance lookup) at 256x256 (R2R-CE depth) and
640x480 (RxR-CE), on a procedurally generated apartment (part A's generator, seed 0) and on the real
van-gogh room mesh, next to the bare ``cast_rays`` call on the same rays (the baseline); the
simulator's overhead is ``render / cast_rays - 1`` (target: under 50 %). Poses: 12 headings at the
centre of the navigable map, camera at the preset height. Medians over repeated runs.

Geodesic: one distance field (Dijkstra from a new goal cell, no cache) on a 400 x 400 grid
(20 m x 20 m at 5 cm, a room with a lattice of pillars), 16- and 8-neighbour graphs, beside the
100 ms budget; the one-off graph build is shown apart. Also the navigable-map build per scene.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaltool.data.observation import CameraIntrinsics  # noqa: E402
from evaltool.data.pose import camera_pose_habitat  # noqa: E402
from evaltool.geometry.grid import GridFrame  # noqa: E402
from evaltool.sim.geodesic import _graph, distance_field  # noqa: E402
from evaltool.sim.navigable import NavigableConfig, NavigableMap, compute_navigable_map  # noqa: E402
from evaltool.sim.render import Renderer  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
CAMERAS = {"256x256": CameraIntrinsics.from_hfov(90.0, 256, 256), "640x480": CameraIntrinsics.from_hfov(79.0, 640, 480)}


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(times)


def scenes():
    from evaltool.scenes.generator import generate_scene

    out = [("generated apartment (seed 0)", generate_scene(0))]
    mesh = SHARED / "meshes" / "van-gogh-room.mesh.ply"
    if mesh.is_file():
        from evaltool.scenes.loaders import load_scene

        out.append(("van-gogh room (real mesh)", load_scene(mesh, scene_id="van-gogh-room")))
    else:
        print(f"(van-gogh mesh not found at {mesh}; skipped)")
    return out


def interleaved(bare, frame, repeats: int) -> tuple[float, float, float]:
    """Min ms of each and the median per-repeat ratio, the two run alternately (the machine is shared,
    so alternating and taking minima keeps other load out of the comparison)."""
    b_times, f_times = [], []
    for _ in range(repeats):
        b_times.append(median_ms(bare, 1))
        f_times.append(median_ms(frame, 1))
    ratio = statistics.median(f / b for f, b in zip(f_times, b_times, strict=True))
    return min(b_times), min(f_times), ratio


def bench_render(name, scene) -> None:
    renderer = Renderer(scene)  # imports open3d before the map build is timed
    t = time.perf_counter()
    navmap = compute_navigable_map(scene, caster=renderer.caster)
    build_ms = 1000.0 * (time.perf_counter() - t)
    centre = navmap.snap(navmap.cell_centers(np.argwhere(navmap.grid).mean(axis=0)))
    eye = centre + np.array([0.0, 1.5, 0.0])
    poses = [camera_pose_habitat(eye, h) for h in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    print(f"\n{name}: {len(scene.faces)} triangles, navigable {navmap.area:.2f} m^2 (map built in {build_ms:.0f} ms)")
    print(f"  {'size':8s} {'cast_rays ms':>13s} {'render ms':>10s} {'ratio':>6s} {'overhead':>9s} {'+rgb ms':>8s}")
    for size, intr in CAMERAS.items():
        rays = [renderer.caster.tensor(renderer.rays(intr, T).numpy().copy()) for T in poses]
        renderer.render(intr, poses[0])  # warm-up
        reps = 7 if intr.width > 300 else 21

        def bare(rays=rays):
            for r in rays:
                renderer.caster.cast(r)["t_hit"].numpy()

        def frame(intr=intr):
            for T in poses:
                renderer.render(intr, T, 0.0, 10.0, with_rgb=False)

        def frame_rgb(intr=intr):
            for T in poses:
                renderer.render(intr, T, 0.0, 10.0)

        b, f, ratio = interleaved(bare, frame, reps)
        c = median_ms(frame_rgb, 3) / len(poses)
        n = len(poses)
        print(f"  {size:8s} {b / n:13.2f} {f / n:10.2f} {ratio:6.2f} {100 * (ratio - 1):8.0f}% {c:8.2f}")


def pillar_grid(side_cells: int = 400) -> np.ndarray:
    grid = np.ones((side_cells, side_cells), dtype=bool)
    grid[:3], grid[-3:], grid[:, :3], grid[:, -3:] = False, False, False, False
    for r in range(20, side_cells - 10, 40):
        for c in range(20, side_cells - 10, 40):
            grid[r : r + 8, c : c + 8] = False
    return grid


def bench_geodesic() -> None:
    grid = pillar_grid()
    frame = GridFrame(origin=(0.0, 0.0), resolution=0.05, shape=grid.shape)
    print(f"\ngeodesic distance field, {grid.shape[0]}x{grid.shape[1]} cells at 5 cm ({grid.sum()} navigable), budget 100 ms")
    print(f"  {'neighbours':10s} {'graph build ms':>15s} {'field ms':>9s} {'field / budget':>15s}")
    rng = np.random.default_rng(0)
    cells = np.argwhere(grid)
    for conn in (16, 8):
        navmap = NavigableMap(grid, frame, 0.0, "bench/pillars", NavigableConfig(connectivity=conn))
        t = time.perf_counter()
        _graph(navmap)
        build = 1000.0 * (time.perf_counter() - t)
        goals = navmap.cell_centers(cells[rng.choice(len(cells), 9, replace=False)])
        it = iter(goals)
        field = median_ms(lambda navmap=navmap, it=it: distance_field(navmap, next(it)), 9)
        print(f"  {conn:10d} {build:15.1f} {field:9.1f} {field / 100.0:15.2f}")


if __name__ == "__main__":
    for name, scene in scenes():
        bench_render(name, scene)
    bench_geodesic()
