"""Example BEV renders per table: the default row's first episode run again, the BEV the decision maker
saw captured at its decisions, up to :data:`FRAMES` of them side by side in one PNG.

The episode runs with the same config and seed as in the table (deterministic, so it is the table's
episode), in the parent process, writing no run folder. Decisions stand for the grounding events
until the loop reports those to its hooks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evaltool.agent.policy import EpisodeHooks
from evaltool.agent.truth import GroundTruth
from evaltool.runs.runner import Scenes, episode_env, seed_episode

#: BEV frames per example (evenly spaced over the episode's decisions)
FRAMES = 4


class _Capture(EpisodeHooks):
    def __init__(self):
        self.frames: list[tuple[int, str, np.ndarray]] = []

    def on_decision(self, index, *, candidates, candidate_id, rationale, target=None, stop=False,
                    decision_maker="", bev=None, **_) -> None:
        if bev is not None:
            self.frames.append((index, "stop" if stop else "no candidate chosen" if candidate_id is None else f"candidate {candidate_id}", np.asarray(bev())))


def rerun_first_episode(state):
    """``state``'s (a runner ``RunState``) first episode run again as the run ran it: (episode, its
    simulator after the run, the decisions' BEV captures); ``None`` without episodes."""
    from dataclasses import replace

    if not state.episodes:
        return None
    ep, cfg = state.episodes[0], state.spec.config
    # the simulator the run drove (its depth noise, sparse frames), recording nothing
    env = episode_env(state.policy, ep, Scenes(state.root, state.preset), replace(cfg, record=replace(cfg.record, enabled=False)))
    hooks = _Capture()
    seed_episode(cfg, ep.episode_id)
    state.policy.run_episode(env, hooks, truth=GroundTruth.from_env(env))  # privileged parts get it, as in the run
    return ep, env, hooks


def example_bevs(state, path: Path) -> Path | None:
    """Run ``state``'s (a runner ``RunState``) first episode once more and save its BEV strip to
    ``path``; ``None`` when the policy shows no BEV (e.g. the reference policy)."""
    import cv2

    rerun = rerun_first_episode(state)
    if rerun is None:
        return None
    ep, _, hooks = rerun
    if not hooks.frames:
        return None
    pick = np.unique(np.linspace(0, len(hooks.frames) - 1, min(FRAMES, len(hooks.frames))).round().astype(int))
    tiles = []
    for i in pick:
        index, what, img = hooks.frames[i]
        tile = cv2.cvtColor(np.ascontiguousarray(img[..., :3], dtype=np.uint8), cv2.COLOR_RGB2BGR)
        cv2.putText(tile, f"episode {ep.episode_id}, decision {index}: {what}", (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(tile)
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 0, 4, cv2.BORDER_CONSTANT, value=(255, 255, 255)) for t in tiles]
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.hconcat(tiles)):
        return None
    return path
