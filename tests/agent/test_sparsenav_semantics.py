"""The semantic loop (steps 2-4) end to end in the simulator: scopes, calls, records, BEV labels."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.errors import ConfigError
from evaltool.scenes.resolve import open_scene
from evaltool.sim.env import SimEnv
from tests.runs.bench import load_tiny

pytestmark = pytest.mark.slow  # a few simulated episodes (~5 s each here)


class _Hooks(EpisodeHooks):
    def __init__(self):
        self.records, self.landmarks, self.bevs = [], [], {}

    def on_decision(self, index, *, bev=None, **kw):
        if bev is not None and index in (4, 5, 6, 7):
            self.bevs[index] = bev()

    def on_perception(self, index, record, *, trigger, segmenter, landmarks=None):
        self.records.append(record)
        if landmarks is not None:
            self.landmarks.append(landmarks)


def _episode(tiny_bench, override, k=0, max_steps=200):
    _, root, build = tiny_bench
    ep = load_tiny(build)[k]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", max_steps=max_steps)
    hooks = _Hooks()
    out = make_policy("sparsenav", {"decision_maker": "oracle", **override}).run_episode(env, hooks)  # the oracle chooses
    return out, hooks, env


@pytest.fixture(scope="module")
def instruction_run(tiny_bench):
    return _episode(tiny_bench, {"semantic_scope": "instruction"})


def test_instruction_scope_grounds_the_active_landmarks(instruction_run):
    out, hooks, env = instruction_run
    p = out.stats["perception"]
    assert out.reason == "stop" and p["segmentation_calls"] >= 1
    assert p["segmentation_calls"] == sum(r["fired"] for r in p["decisions"]) == sum(r["fired"] for r in hooks.records)
    assert p["segmentation_pixels"] == p["segmentation_calls"] * 256 * 256
    assert [r["decision"] for r in p["decisions"]] == list(range(len(p["decisions"])))
    fired = [r for r in p["decisions"] if r["fired"]]
    # the query is the active sub-instruction's labels and the rules manager's look-ahead ones
    assert all(r["query"] == [*r["active"], *r["lookahead"]] and r["active"] for r in fired)
    # the one call fires on the look-ahead rug: a landmark not yet localized (the per-decision variant's
    # correct trigger) but not of the active sub-instruction, so not relevant under the paper's definition;
    # the active sub-instruction's cabinet comes into view later (an appearance event)
    assert any(r["relevant_unlocalized"] for r in fired) and not any(r["relevant"] for r in fired)
    assert any(r["relevant"] for r in p["decisions"])
    # every entry's label was queried, and entries sit near a real object of that category
    labels = set(p["queried_labels"])
    assert p["landmarks"] and {e["label"] for e in p["landmarks"]} <= labels
    scene = env.scene
    for e in p["landmarks"]:
        d = min(np.linalg.norm(np.asarray(e["center"]) - o.center) for o in scene.objects.values() if o.category == e["label"])
        assert d < 1.0, (e, d)


def test_landmarks_are_drawn_on_the_bev(instruction_run, tiny_bench):
    _, hooks, _ = instruction_run
    _, plain_hooks, _ = _episode(tiny_bench, {"semantic_scope": "none"})
    first = next(r["decision"] for r in hooks.records if r["updated"])
    later = [k for k in sorted(hooks.bevs) if k > first and k in plain_hooks.bevs]
    assert later, (first, sorted(hooks.bevs))
    # the oracle maker ignores landmarks, so both runs took the same path: only the labels differ
    assert not np.array_equal(hooks.bevs[later[0]], plain_hooks.bevs[later[0]])


def test_dense_scope_prompts_every_category_and_fires_for_the_instruction_query(instruction_run, tiny_bench):
    out_i, _, _ = instruction_run
    out_d, hooks, _ = _episode(tiny_bench, {"semantic_scope": "dense"})
    p_i, p_d = out_i.stats["perception"], out_d.stats["perception"]
    assert len(hooks.records[0]["query"]) == 35  # the catalogue's vocabulary
    assert p_d["segmentation_calls"] >= 1 and p_d["decoder_passes"] == 35 * p_d["segmentation_calls"] > p_i["decoder_passes"]
    fired = [r for r in hooks.records if r["fired"]]
    # on demand it fires for something new of the instruction's query, never for another category in view
    for r in fired:
        named = set(r["reason"].split(": ", 1)[1].split(", "))
        assert named <= set(r["active"]) | set(r["lookahead"]), r["reason"]


def test_scope_none_has_no_perception_block(tiny_bench):
    out, hooks, _ = _episode(tiny_bench, {"semantic_scope": "none"}, max_steps=60)
    assert "perception" not in out.stats and hooks.records == []


def test_stand_ins_name_every_privileged_part():
    d = make_policy("sparsenav", {"decision_maker": "oracle", "semantic_scope": "instruction", "segmenter": "box"}).describe()
    text = " | ".join(d["stand_ins"])
    assert "oracle (geodesic" in text and "segmenter: oracle" in text and "2-D box" in text and "visibility:" in text
    periodic = make_policy("sparsenav", {"semantic_scope": "instruction", "schedule": "periodic"}).describe()
    assert not any(s.startswith("visibility") for s in periodic["stand_ins"])  # the periodic trigger reads no visibility
    with pytest.raises(ConfigError, match="trigger_config.period = 0"):
        make_policy("sparsenav", {"semantic_scope": "instruction", "schedule": "periodic", "trigger_config": {"period": 0}})
    with pytest.raises(ConfigError, match="unknown key 'policy_config.segmenter_config.miss'"):
        make_policy("sparsenav", {"segmenter_config": {"miss": 0.1}})


def test_full_instruction_mode_keeps_every_label_queried(tiny_bench):
    out, hooks, _ = _episode(tiny_bench, {"semantic_scope": "instruction", "instruction_mode": "full"}, max_steps=120)
    queries = {tuple(r["query"]) for r in hooks.records}
    assert len(queries) == 1 and len(next(iter(queries))) >= 2  # one sub-goal with all labels, never emptied
