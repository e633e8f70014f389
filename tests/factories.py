"""Small factories for episodes and trajectories shared by the tests."""

from __future__ import annotations

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.trajectory import Trajectory


def make_episode(
    episode_id: str = "1",
    start=(0.0, 0.0, 0.0),
    goal=(0.0, 0.0, -5.0),
    gt_locations=None,
    scene_id: str = "mp3d/test/test.glb",
    instruction_id: str | None = None,
) -> Episode:
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    return Episode(
        episode_id=str(episode_id),
        scene_id=scene_id,
        start_position=start,
        start_rotation=(0.0, 0.0, 0.0, 1.0),
        goals=(Goal(position=goal, radius=3.0),),
        instruction=Instruction(text="walk", instruction_id=instruction_id),
        reference_path=np.stack([start, goal]),
        gt_locations=None if gt_locations is None else np.asarray(gt_locations, dtype=float),
    )


def make_trajectory(episode_id: str, positions, stop: bool = True, distance_to_goal=None) -> Trajectory:
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    return Trajectory(
        episode_id=str(episode_id),
        positions=pos,
        stop_called=stop,
        num_actions=len(pos) - 1,
        distance_to_goal=None if distance_to_goal is None else np.asarray(distance_to_goal, dtype=float),
    )


def straight_line(a, b, step: float = 0.25) -> np.ndarray:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
    return a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]


def write_gt_replay(gt_file, out, count: int) -> list[str]:
    """Predictions replaying the gt locations of the first ``count`` episodes of a VLN-CE gt file (STOP
    at the end), written to ``out`` as a leaderboard file; returns their episode ids."""
    import gzip
    import json
    from pathlib import Path

    gt = json.loads(gzip.open(gt_file).read())
    ids = sorted(gt, key=int)[:count]
    preds = {k: [{"position": p, "heading": 0.0, "stop": i == len(gt[k]["locations"]) - 1}
                 for i, p in enumerate(gt[k]["locations"])] for k in ids}
    Path(out).write_text(json.dumps(preds))
    return ids
