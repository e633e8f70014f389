"""The episode loop's decision step (agent/loop.py) and what SparseNav builds it from: the trigger
factory and the one list of components that need the ground truth."""

from __future__ import annotations

import pytest

from evaltool.agent.loop import LoopStep
from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.errors import ConfigError
from evaltool.perception.triggers import AlwaysTrigger, PeriodicTrigger, SubinstructionConfig, make_trigger
from evaltool.scenes.resolve import open_scene
from evaltool.sim.env import SimEnv
from tests.runs.bench import load_tiny


class _Calls(EpisodeHooks):
    """Every hook call in order: (hook, decision index)."""

    def __init__(self):
        self.calls: list[tuple[str, int]] = []
        self.records: list[dict] = []

    def on_progress(self, index, active, completed, query):
        self.calls.append(("progress", index))

    def on_perception(self, index, record, *, trigger, segmenter, landmarks=None):
        self.calls.append(("perception", index))
        self.records.append(record)

    def on_decision(self, index, **kw):
        self.calls.append(("decision", index))


def _loop(tiny_bench, config, *, decisions=True):
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", max_steps=60)
    loop = make_policy("sparsenav", config).start_episode(env, None, decisions=decisions)
    loop.observe(env.reset())
    return loop, env


def test_a_decision_step_runs_the_papers_order_and_returns_the_decision_and_its_record(tiny_bench):
    loop, env = _loop(tiny_bench, {"decision_maker": "oracle", "schedule": "continuous"})
    hooks = _Calls()
    first = loop.decide(hooks)
    assert isinstance(first, LoopStep) and first.index == 0 and loop.index == 1
    assert hooks.calls == [("progress", 0), ("perception", 0), ("decision", 0)]  # steps 2, 3-4, 5-6
    # the record the hooks got is the one returned; the continuous schedule fires wherever there is a query
    assert first.record is hooks.records[0] and first.record["decision"] == 0 and first.record["step"] == 0
    assert first.record["fired"] == bool(first.query) and tuple(first.record["query"]) == first.query
    assert first.candidates and first.chosen in first.candidates and first.chosen.id == first.decision.candidate_id
    taken, _ = loop.execute(first.chosen)  # the simulator driver acts on it; the next decision is index 1
    assert taken == env.num_actions and (taken > 0 or any(k.startswith("follower-") for k in loop.stats))
    assert loop.decide(hooks).index == 1 and hooks.calls[-1] == ("decision", 1)


def test_a_loop_without_decisions_perceives_and_builds_candidates_only(tiny_bench):
    loop, _ = _loop(tiny_bench, {"decision_maker": "oracle", "semantic_scope": "none"}, decisions=False)
    hooks = _Calls()
    s = loop.decide(hooks, index=7)  # a replay numbers its decision points itself
    assert (s.index, s.decision, s.chosen, s.record) == (7, None, None, None) and loop.index == 8
    assert hooks.calls == [("progress", 7)] and s.candidates
    assert not loop.decides and loop.maker_truth is None  # the privileged oracle is not even built


def test_the_trigger_factory_resolves_every_schedule():
    assert isinstance(make_trigger("continuous", "subinstruction", {"cooldown": 9}), AlwaysTrigger)  # reads no settings
    p = make_trigger("periodic", "subinstruction", {"period": 4})
    assert isinstance(p, PeriodicTrigger) and p.config.period == 4
    s = make_trigger("on-demand", "subinstruction", SubinstructionConfig(cooldown=1))
    assert s.name == "subinstruction" and s.config.cooldown == 1 and s.needs_visibility
    assert make_trigger("on-demand", "visibility").needs_visibility
    with pytest.raises(ConfigError, match="schedule = 'sometimes': expected one of continuous, periodic, on-demand"):
        make_trigger("sometimes", "periodic")
    with pytest.raises(ConfigError, match="policy_config.trigger_config"):
        make_trigger("on-demand", "subinstruction", {"period": 2})  # the periodic trigger's key


def test_the_components_that_need_truth_are_listed_once_by_what_they_read():
    default = make_policy("sparsenav")  # language-rules, rules manager, oracle segmenter, subinstruction trigger
    assert default.needs_truth() == {"scene": [], "instructions": [], "instances": ["oracle", "visibility stand-in"]}
    oracle = make_policy("sparsenav", {"decision_maker": "oracle", "semantic_scope": "none"})
    assert oracle.needs_truth() == {"scene": ["oracle"], "instructions": [], "instances": []}
    assert oracle.needs_truth(decisions=False) == {"scene": [], "instructions": [], "instances": []}
    periodic_box = make_policy("sparsenav", {"schedule": "periodic", "segmenter": "box", "instruction_manager": "annotated"})
    assert periodic_box.needs_truth() == {"scene": [], "instructions": ["annotated"], "instances": ["box"]}  # box over oracle
