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
def test_bev_view_cannot_change_its_choices():
    sc = t_junction()
    ep = episode(sc.scene_id, "Turn right at the couch. Stop next to the lamp.", (5.0, 0.0, -5.2))
    _, base, _, _ = _run(sc, ep)
    _, other, _, _ = _run(sc, ep, {"bev_view": "global_north_up", "bev_size": [256, 256]})
    assert np.array_equal(base.positions, other.positions)  # it reads no BEV image: same trajectory, by construction


@pytest.mark.slow
def test_without_semantics_it_stops_at_the_landmark_it_recognises_in_its_frames():
    """Scope none: M_S stays empty; the frame-recognition stand-in's sightings in E_t alone bring it to
    the plant and stop it there. Without them (recognition off, or E_t of 0 frames) it never stops."""
    sc = corridor()
    ep = episode(sc.scene_id, "Walk down the hallway and stop next to the plant.", (0.0, 0.0, -9.3))
    metrics, traj, hooks, outcome = _run(sc, ep, {"semantic_scope": "none"})
    assert outcome.reason == "stop" and metrics["sr"] == 1.0, hooks.decisions
    assert any("plant seen" in r for _, r, *_ in hooks.decisions)
    for blind in ({"frame_memory": 0}, {"decision_maker_config": {"recognition": {"enabled": False}}}):
        _, _, hooks, outcome = _run(sc, ep, {"semantic_scope": "none", **blind}, max_steps=120)
        assert outcome.reason == "step-limit" and not any("seen" in r for _, r, *_ in hooks.decisions)


@pytest.mark.parametrize("k", [1, 3])
def test_the_loop_hands_the_maker_sightings_of_e_t_only(k):
    """The decision context's sightings come from the frames E_t holds (at most ``frame_memory``), and
    carry no position; the maker never gets the truth handle."""
    from evaltool.data.actions import Action

    sc = corridor()
    ep = episode(sc.scene_id, "Walk down the hallway and stop next to the plant.", (0.0, 0.0, -9.3))
    env = SimEnv(sc, ep, "r2r", max_steps=50)
    exact = {"decision_maker_config": {"recognition": {"miss_rate": 0.0}}}  # every frame's plant is recognised
    loop = make_policy("sparsenav", {**CONFIG, **exact, "semantic_scope": "none", "frame_memory": k}).start_episode(env, None)
    loop.observe(env.reset())
    for _ in range(4):
        loop.act(Action.FORWARD)
    ctx = loop.context(0, [])
    seen = ctx.sightings
    assert seen and {s.label for s in seen} == {"plant"} and {s.age for s in seen} == set(range(k)) and ctx.truth is None
    assert all(set(vars(s)) == {"label", "bearing", "size", "age"} and abs(s.bearing) < 0.2 for s in seen)  # ahead
