"""The SparseNav geometric loop with the privileged oracle: measured SR, candidate-set switch, configs."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.agent.decision import DECISION_MAKERS, DecisionContext
from evaltool.agent.policy import POLICIES, EpisodeHooks, make_policy
from evaltool.agent.sparsenav import SparseNavConfig
from evaltool.agent.truth import GroundTruth
from evaltool.errors import ConfigError, RegistryError
from evaltool.scenes.resolve import open_scene
from evaltool.scoring import ScoreOptions, score
from evaltool.sim.env import SimEnv
from tests.runs.bench import load_tiny


class KindHooks(EpisodeHooks):
    def __init__(self):
        self.kinds: set[str] = set()
        self.decisions = []

    def on_decision(self, index, *, candidates, candidate_id, rationale, **kw):
        self.kinds.update(c["kind"] for c in candidates)
        self.decisions.append((candidate_id, rationale, kw.get("stop")))


def _run(tiny_bench, candidate_set, episodes=None, max_steps=None):
    _, root, build = tiny_bench
    eps = load_tiny(build)[: episodes or None]
    policy = make_policy("sparsenav-oracle", {"candidate_set": candidate_set})
    trajs, hooks = {}, KindHooks()
    for ep in eps:
        env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", max_steps=max_steps)
        policy.run_episode(env, hooks)
        trajs[ep.episode_id] = env.trajectory()
    return eps, trajs, hooks, root


def test_oracle_loop_reaches_the_goals(tiny_bench):
    eps, trajs, hooks, root = _run(tiny_bench, "frontier+front+sides")
    result = score(eps, trajs, ScoreOptions(distance=f"geodesic:{root}", n_boot=0))
    # measured on this 4-episode apartment (4-6.5 m paths): 4/4, each stopping 0.8-1.0 m from the goal
    assert result.metrics["sr"] == 1.0
    assert max(t.num_actions for t in trajs.values()) < 500
    for t in trajs.values():
        assert t.stop_called and t.distance_to_goal[-1] < 1.0  # the oracle's stop radius
    assert any("geodesic" in r for _, r, _ in hooks.decisions)
    assert hooks.decisions[-1][2] is True  # the last decision is the stop


@pytest.mark.parametrize(("candidate_set", "allowed", "required"), [
    ("frontier", {"frontier"}, {"frontier"}),
    ("local", {"local-front", "local-left", "local-right"}, {"local-front"}),
    ("frontier+front", {"frontier", "local-front"}, {"local-front"}),
    ("frontier+front+sides", {"frontier", "local-front", "local-left", "local-right"}, {"local-left", "local-right"}),
])
def test_candidate_set_switch_changes_the_kinds_offered(tiny_bench, candidate_set, allowed, required):
    _, _, hooks, _ = _run(tiny_bench, candidate_set, episodes=1, max_steps=150)
    assert hooks.kinds <= allowed
    assert required <= hooks.kinds


class _Cand:
    def __init__(self, cid, position, visited=False):
        from evaltool.geometry.candidates import CandidateKind

        self.id, self.position, self.visited, self.kind = cid, np.asarray(position, float), visited, CandidateKind.FRONTIER


class _Map:
    def habitat_height(self):
        return 0.0


def _ctx(cands, agent_plane=(0.0, 0.0)):
    goal = np.array([0.0, 0.0, -5.0])  # plane (5, 0)
    truth = GroundTruth({}, (), lambda pts: np.linalg.norm(np.asarray(pts) - goal, axis=1))
    return DecisionContext(task=None, index=0, step=0, agent_plane=np.asarray(agent_plane, float), heading=0.0,
                           candidates=cands, omap=_Map(), truth=truth)


def test_oracle_picks_the_nearest_unvisited_candidate_and_stops_inside_the_radius():
    maker = DECISION_MAKERS.get("oracle")()
    near_visited = _Cand(0, [0, 0, -4.5], visited=True)
    mid, far = _Cand(1, [0, 0, -3.0]), _Cand(2, [0, 0, 2.0])
    d = maker.decide(_ctx([far, near_visited, mid]))
    assert d.candidate_id == 1 and not d.stop
    assert "2.00 m" in d.rationale  # candidate 1 is 2 m from the goal
    assert maker.decide(_ctx([near_visited])).candidate_id == 0  # all visited: the nearest of all
    stop = maker.decide(_ctx([mid], agent_plane=(4.2, 0.0)))
    assert stop.stop and stop.candidate_id is None
    assert maker.check_stop(_ctx([], agent_plane=(4.5, 0.0)))
    assert maker.check_stop(_ctx([], agent_plane=(3.0, 0.0))) is None


def test_configs_are_validated():
    with pytest.raises(RegistryError, match="did you mean 'frontier'"):
        make_policy("sparsenav-oracle", {"candidate_set": "frontiers"})
    with pytest.raises(ConfigError, match="semantic_scope = 'dens': expected one of none, dense, instruction"):
        SparseNavConfig(semantic_scope="dens")
    with pytest.raises(ConfigError, match="stop_radius"):
        make_policy("sparsenav-oracle", {"decision_maker_config": {"stop_radius": 0}})
    with pytest.raises(ConfigError, match="unknown key 'policy_config.candidate'"):
        make_policy("sparsenav-oracle", {"candidate": "frontier"})
    assert {"reference", "sparsenav", "sparsenav-oracle"} <= set(POLICIES.names())
    d = make_policy("sparsenav-oracle", {"candidate_set": "local"}).describe()
    assert (d["decision_maker"], d["candidate_set"], d["semantic_scope"]) == ("oracle", "local", "none")
    assert any("oracle" in s for s in d["stand_ins"]) and any("semantics: none" in s for s in d["stand_ins"])


@pytest.mark.parametrize(("override", "message"), [
    ({"instruction_manager": "rule"}, "did you mean 'rules'"),
    ({"instruction_mode": "sub"}, "instruction_mode = 'sub': expected one of subinstructions, full"),
    ({"schedule": "sometimes"}, "schedule = 'sometimes'"),
    ({"semantic_scope": "all"}, "semantic_scope = 'all': expected one of none, dense, instruction"),
    ({"frame_memory": -1}, "frame_memory = -1"),
    ({"frame_memory": 1.5}, "frame_memory = 1.5: expected int"),
    ({"progress_tracking": "yes"}, "progress_tracking = 'yes': expected bool"),
    ({"landmark_memory": 1}, "landmark_memory = 1: expected bool"),
    ({"trigger": "sub-instruction"}, "unknown trigger 'sub-instruction'.*did you mean 'subinstruction'"),
    ({"segmenter": "sam2"}, "unknown segmenter 'sam2'.*did you mean 'sam3'"),
    ({"segmenter": "box", "segmenter_config": {"base": "vlm-coarse"}}, "expected a mask segmenter"),
    ({"semantic_scope": "instruction", "trigger_config": {"cooldown": -2}}, "trigger_config.cooldown = -2"),
    ({"memory": {"match_radius": 0}}, "memory.match_radius = 0"),
    ({"memory": {"centre": "middle"}}, "memory.centre = 'middle'"),
    ({"memory": {"radius": 1}}, "unknown key 'policy_config.memory.radius'"),
    ({"visibility": {"miss_rate": 1.5}}, "visibility.miss_rate = 1.5"),
    ({"visibility": {"min_pixels": 0}}, "visibility.min_pixels = 0"),
    ({"decision_maker": "oracle", "decision_maker_config": {"progress_radius": -1}}, "progress_radius = -1"),
])
def test_perception_config_fields_are_validated(override, message):
    with pytest.raises((ConfigError, RegistryError), match=message):
        make_policy("sparsenav", override)


def test_annotated_manager_is_a_named_stand_in():
    d = make_policy("sparsenav", {"instruction_manager": "annotated"}).describe()
    assert d["instruction_manager"] == "annotated"
    assert any("annotated" in s for s in d["stand_ins"]) and any("oracle" in s for s in d["stand_ins"])


@pytest.mark.parametrize("dry_run, words", [(False, "vlm fallback: 'language-rules' decides"),
                                             (True, "vlm dry run: no request is sent; every decision is the fallback 'language-rules'")])
def test_vlm_maker_names_its_fallback_as_a_stand_in(dry_run, words):
    cfg = {"decision_maker": "vlm", "decision_maker_config": {"client": {"model": "m", "base_url": "http://127.0.0.1:9/v1",
                                                                        "api_key_env": "", "cache_mode": "off"},
                                                             "dry_run": dry_run}}
    stand_ins = make_policy("sparsenav", cfg).describe()["stand_ins"]
    assert sum(words in s for s in stand_ins) == 1


@pytest.mark.parametrize("cfg, named", [
    ({}, True),
    ({"semantic_scope": "none"}, True),
    ({"frame_memory": 0}, False),  # E_t holds no frame: nothing to recognise
    ({"decision_maker_config": {"recognition": {"enabled": False}}}, False),
    ({"decision_maker": "vlm", "decision_maker_config": {"dry_run": True, "client": {"model": "m"}}}, True),  # its fallback's
    ({"decision_maker": "oracle"}, False),
])
def test_frame_recognition_is_a_named_stand_in_where_a_maker_reads_it(cfg, named):
    stand_ins = make_policy("sparsenav", cfg).describe()["stand_ins"]
    assert sum(s.startswith("frame recognition: privileged") for s in stand_ins) == int(named)


def test_frame_stride_and_unread_settings_follow_what_the_components_read():
    from evaltool.agent.policy import make_policy
    from evaltool.sim.presets import get_preset

    r2r, rxr = get_preset("r2r"), get_preset("rxr")
    rules = make_policy("sparsenav", {"decision_maker": "language-rules"})
    assert rules.frame_stride(r2r) == 1 and rules.frame_stride(rxr) == 2  # the map's auto depth stride
    # E_t reaches the rules through the frame-recognition stand-in: frame_memory is read, the BEV is not
    assert set(rules.unread_config()) == {"bev_view", "bev_size"}
    blind = make_policy("sparsenav", {"decision_maker_config": {"recognition": {"enabled": False}}})
    assert set(blind.unread_config()) == {"bev_view", "bev_size", "frame_memory"}
    assert "reads no frames of E_t" in blind.unread_config()["frame_memory"]
    assert "language-rules decision maker reads no BEV image" in rules.unread_config()["bev_view"]
    vlm = {"decision_maker": "vlm", "decision_maker_config": {"dry_run": True, "client": {"model": "m"}}}
    assert make_policy("sparsenav", {**vlm, "frame_memory": 3}).frame_stride(rxr) == 1  # E_t's frames go to the model
    assert make_policy("sparsenav", {**vlm, "frame_memory": 0}).frame_stride(rxr) == 2
    assert make_policy("sparsenav", vlm).unread_config() == {}  # it sends the BEV render
    assert make_policy("sparsenav", {"map": {"depth_stride": 1}}).frame_stride(rxr) == 1
    assert make_policy("reference", None).frame_stride(rxr) == 1
    assert rules.frame_ceiling(r2r) == (r2r.agent_height, 0.05)  # the map's z_max and min_depth
    assert make_policy("sparsenav", {**vlm, "frame_memory": 3}).frame_ceiling(rxr) is None  # whole frames to the model
    assert make_policy("reference", None).frame_ceiling(rxr) is None


def test_depth_stride_sets_only_the_stride_of_the_preset_derived_map():
    from evaltool.agent.policy import make_policy
    from evaltool.errors import ConfigError
    from evaltool.sim.presets import get_preset

    rxr = get_preset("rxr")
    mc = make_policy("sparsenav", {"depth_stride": 3}).map_config(rxr)
    assert (mc.depth_stride, mc.z_max, mc.agent_radius, mc.max_depth) == (3, rxr.agent_height, rxr.agent_radius, rxr.max_depth)
    assert make_policy("sparsenav", {"depth_stride": 3}).frame_stride(rxr) == 3
    assert make_policy("sparsenav", None).map_config(rxr).depth_stride == "auto"
    for bad in (0, "two", 1.5, True):
        with pytest.raises(ConfigError, match="depth_stride"):
            make_policy("sparsenav", {"depth_stride": bad})
    with pytest.raises(ConfigError, match="set map.depth_stride instead"):
        make_policy("sparsenav", {"depth_stride": 2, "map": {"depth_stride": 1}})


def test_sparsenav_defaults_are_the_tables_sparsenav_default():
    """``sparsenav`` with no config is the base every ablation table starts from (less its speed
    choice ``depth_stride``); the privileged oracle is asked for by name."""
    from pathlib import Path

    import yaml

    import evaltool.ablate

    base = yaml.safe_load((Path(evaltool.ablate.__file__).parent / "tables/bases/sparsenav.yaml").read_text())
    assert base["policy"] == "sparsenav"
    d = make_policy("sparsenav").describe()
    for key, value in base["policy_config"].items():
        if key != "depth_stride":
            assert d["config"][key] == value, key
    assert d["decision_maker"] == "language-rules" and not DECISION_MAKERS.get("language-rules").privileged
    assert not any("oracle (geodesic" in s for s in d["stand_ins"])
    o = make_policy("sparsenav-oracle").describe()
    assert (o["decision_maker"], o["semantic_scope"]) == ("oracle", "none")
    # a plain SparseNavConfig naming the oracle still builds the oracle variant
    assert make_policy("sparsenav-oracle", SparseNavConfig(decision_maker="oracle")).config.decision_maker == "oracle"
    with pytest.raises(ConfigError, match="runs the oracle decision maker, not 'language-rules'"):
        make_policy("sparsenav-oracle", SparseNavConfig())
