"""language-rules in the closed loop (rules instruction manager, instruction-scope grounding with the
oracle segmenter and the visibility stand-in): a straight corridor and a T-junction."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.scoring import ScoreOptions, score
from evaltool.sim.env import SimEnv
from tests.agent.corridors import corridor, episode, t_junction

CONFIG = {"decision_maker": "language-rules", "semantic_scope": "instruction", "instruction_manager": "rules"}


class Hooks(EpisodeHooks):
    def __init__(self):
        self.decisions = []

    def on_decision(self, index, *, candidates, candidate_id, rationale, **kw):
        self.decisions.append((candidate_id, rationale, kw.get("stop"), kw.get("subinstruction_complete")))


def _run(scene, ep, config=None, max_steps=300):
    env = SimEnv(scene, ep, "r2r", max_steps=max_steps)
    hooks = Hooks()
    outcome = make_policy("sparsenav", {**CONFIG, **(config or {})}).run_episode(env, hooks)
    traj = env.trajectory()
    result = score([ep], {ep.episode_id: traj}, ScoreOptions(distance="euclidean", n_boot=0))
    return result.metrics, traj, hooks, outcome


@pytest.mark.slow
def test_straight_corridor_sr_1():
    sc = corridor()
    ep = episode(sc.scene_id, "Walk down the hallway and stop next to the plant.", (0.0, 0.0, -9.3))
    metrics, traj, hooks, outcome = _run(sc, ep)
    assert outcome.reason == "stop" and metrics["sr"] == 1.0, hooks.decisions
    assert traj.stop_called and float(np.linalg.norm(traj.positions[-1] - ep.goals[0].position)) < 1.5


@pytest.mark.slow
@pytest.mark.parametrize("side,x", [("left", -5.0), ("right", 5.0)])
def test_t_junction_turns_the_side_the_instruction_names(side, x):
    sc = t_junction()
    ep = episode(sc.scene_id, f"Turn {side} at the couch. Stop next to the lamp.", (x, 0.0, -5.2))
    metrics, traj, hooks, outcome = _run(sc, ep)
    assert metrics["sr"] == 1.0, hooks.decisions
    assert np.sign(traj.positions[-1][0]) == np.sign(x)  # ended in the named arm (Habitat -X is left)
    assert any(c for *_, c in hooks.decisions)  # sub-goals completed on the way


@pytest.mark.slow
def test_bev_view_and_frame_memory_cannot_change_its_choices():
    sc = t_junction()
    ep = episode(sc.scene_id, "Turn right at the couch. Stop next to the lamp.", (5.0, 0.0, -5.2))
    _, base, _, _ = _run(sc, ep)
    _, other, _, _ = _run(sc, ep, {"bev_view": "global_north_up", "bev_size": [256, 256], "frame_memory": 4})
    assert np.array_equal(base.positions, other.positions)  # it reads no image: same trajectory, by construction
