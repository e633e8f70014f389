from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest

from evaltool.agent.decision import DECISION_MAKERS
from evaltool.agent.language_rules import Landmark, LanguageRulesConfig, RuleFollower, intent
from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError
from evaltool.geometry.candidates import Candidate, CandidateKind


def cand(i, kind, xy, visited=False):
    p = np.asarray(xy, dtype=float)
    return Candidate(i, CandidateKind(kind), (0, 0), p, np.array([-p[1], 0.0, -p[0]]), visited=visited)


def sub(text, landmarks, verb=None, relation=None, direction=None):
    return NS(text=text, landmarks=tuple(landmarks), verb=verb, relation=relation, direction=direction, places=())


JUNCTION = [cand(0, "local-front", (2.0, 0.0)), cand(1, "frontier", (0.8, 4.0)), cand(2, "frontier", (0.8, -4.0)),
            cand(3, "local-left", (1.4, 1.4)), cand(4, "local-right", (1.4, -1.4))]


@pytest.mark.parametrize("side,expect", [("left", 1), ("right", 2)])
def test_turns_the_side_the_landmark_step_names(side, expect):
    subs = [sub(f"Turn {side} at the couch.", ["couch"], "turn", "at", side), sub("Stop by the lamp.", ["lamp"], "stop", "by")]
    d = RuleFollower(LanguageRulesConfig()).decide(subs, 0, [Landmark("couch", np.array([0.8, 0.0]))], (0.0, 0.0), 0.0, JUNCTION)
    assert d.candidate_id == expect and d.subinstruction_complete and not d.stop


def test_heading_matters_for_the_side():
    # the same junction seen by an agent facing -x: its left is -y
    subs = [sub("Turn left at the couch.", ["couch"], "turn", "at", "left"), sub("Stop.", ["lamp"], "stop")]
    d = RuleFollower(LanguageRulesConfig()).decide(subs, 0, [Landmark("couch", np.array([0.0, 0.0]))], (0.0, 0.0), np.pi, JUNCTION)
    assert d.candidate_id == 2


def test_walks_to_a_far_landmark_before_turning():
    subs = [sub("Turn right at the couch.", ["couch"], "turn", "at", "right"), sub("Stop.", ["lamp"], "stop")]
    d = RuleFollower(LanguageRulesConfig()).decide(subs, 0, [Landmark("couch", np.array([6.0, 0.0]))], (0.0, 0.0), 0.0, JUNCTION)
    assert d.candidate_id == 0 and not d.subinstruction_complete


def test_unknown_landmark_explores_the_nearest_frontier_ahead():
    cands = [cand(0, "frontier", (-3.0, 0.0)), cand(1, "frontier", (3.5, 0.5)), cand(2, "local-front", (2.0, 0.0)),
             cand(3, "frontier", (3.0, 0.0), visited=True)]
    d = RuleFollower(LanguageRulesConfig()).decide([sub("Walk to the sofa.", ["sofa"], "walk", "to")], 0, [], (0, 0), 0.0, cands)
    assert d.candidate_id == 1 and not d.stop


def test_stops_near_the_final_landmark_and_not_before():
    subs = [sub("Walk to the table.", ["table"], "walk", "to"), sub("Stop next to the bed.", ["bed"], "stop", "next to")]
    rules = RuleFollower(LanguageRulesConfig())
    mem = [Landmark("table", np.array([1.0, 0.0])), Landmark("bed", np.array([5.0, 0.0]))]
    far = rules.decide(subs, 1, mem, (0.0, 0.0), 0.0, JUNCTION)
    assert not far.stop and far.candidate_id == 0
    near = rules.decide(subs, 1, mem, (4.0, 0.0), 0.0, JUNCTION)
    assert near.stop and near.subinstruction_complete


def test_reach_completes_and_heads_for_the_next_known_landmark():
    subs = [sub("Walk to the table.", ["table"], "walk", "to"), sub("Stop next to the bed.", ["bed"], "stop", "next to")]
    mem = [Landmark("table", np.array([0.5, 0.0])), Landmark("bed", np.array([1.0, -5.0]))]
    d = RuleFollower(LanguageRulesConfig()).decide(subs, 0, mem, (0.0, 0.0), 0.0, JUNCTION)
    assert d.subinstruction_complete and d.candidate_id == 2


def test_progress_unknown_heads_for_the_final_landmark():
    subs = [sub("Walk to the table.", ["table"], "walk", "to"), sub("Stop next to the bed.", ["bed"], "stop")]
    mem = [Landmark("table", np.array([1.0, 4.0])), Landmark("bed", np.array([1.0, -4.0]))]
    d = RuleFollower(LanguageRulesConfig()).decide(subs, None, mem, (0.0, 0.0), 0.0, JUNCTION)
    assert d.candidate_id == 2 and not d.subinstruction_complete


def test_all_complete_stops():
    d = RuleFollower(LanguageRulesConfig()).decide([sub("Stop.", ["bed"], "stop")], 1, [], (0, 0), 0.0, JUNCTION)
    assert d.stop


@pytest.mark.parametrize("s,last,kind", [
    (sub("Turn left at the couch.", ["couch"], "turn", "at", "left"), False, "turn"),
    (sub("Walk past the couch.", ["couch"], "walk", "past"), False, "past"),
    (sub("Pass between the bed and the desk.", ["bed", "desk"], "pass", "between"), False, "between"),
    (sub("Wait by the sink.", ["sink"], "wait", "by"), False, "stop"),
    (sub("Go into the kitchen toward the fridge.", ["fridge"], "go", "into"), False, "reach"),
    (sub("Walk to the fridge.", ["fridge"], "walk", "to"), True, "stop"),
])
def test_intent(s, last, kind):
    assert intent(s, last) == kind


def test_registered_non_privileged_and_config_is_validated():
    cls = DECISION_MAKERS.get("language-rules")
    assert cls.privileged is False and cls.stand_ins
    with pytest.raises(ConfigError, match="reach_radius"):
        build_dataclass(cls.Config, {"reach_radius": 0}, where="decision_maker_config")
    with pytest.raises(ConfigError, match="unknown key"):
        build_dataclass(cls.Config, {"radius": 1.0}, where="decision_maker_config")


def test_patience_gives_up_on_a_landmark_never_found():
    subs = [sub("Walk past the rug.", ["rug"], "walk", "past"), sub("Stop by the bed.", ["bed"], "stop", "by")]
    rules = RuleFollower(LanguageRulesConfig(patience=2))
    flags = [rules.decide(subs, 0, [], (0, 0), 0.0, JUNCTION).subinstruction_complete for _ in range(3)]
    assert flags == [False, False, True]
    forever = RuleFollower(LanguageRulesConfig())
    assert not any(forever.decide(subs, 0, [], (0, 0), 0.0, JUNCTION).subinstruction_complete for _ in range(20))
    last = RuleFollower(LanguageRulesConfig(patience=1))  # the final sub-goal is never given up
    assert not any(last.decide(subs, 1, [], (0, 0), 0.0, JUNCTION).stop for _ in range(5))


def test_rules_look_ahead_query_lets_an_unseen_step_complete():
    # the rules manager queries the next landmark with the active one; once only that one is localized,
    # the active step (its landmark never seen) counts as passed, and the chain moves on
    from evaltool.perception.instructions import INSTRUCTION_MANAGERS

    rules = INSTRUCTION_MANAGERS.get("rules")()
    goals = rules.decompose("Walk past the couch. Turn left at the lamp. Stop next to the bed.")
    p = rules.start(goals)
    assert "lamp" in rules.query(goals, p)
    follower = RuleFollower(LanguageRulesConfig())
    d = follower.decide(goals, p.active, [Landmark("lamp", np.array([3.0, 0.0]))], (0.0, 0.0), 0.0, JUNCTION)
    assert d.subinstruction_complete and not d.stop and "the next one is known" in d.rationale
    d = follower.decide(goals, p.active, [], (0.0, 0.0), 0.0, JUNCTION)
    assert not d.subinstruction_complete  # nothing localized: it keeps looking (patience 0)


def test_whole_instruction_heads_for_the_latest_named_known_landmark_and_stops_only_at_the_last():
    # full mode: one sub-goal, every label in the order the instruction names them (the route's order)
    whole = [sub("Walk past the table, go through the door and stop by the bed.", ["table", "door", "bed"], "walk")]
    table, bed = Landmark("table", np.array([1.0, 4.0])), Landmark("bed", np.array([1.0, -4.0]))
    d = RuleFollower(LanguageRulesConfig()).decide(whole, 0, [table, bed], (0.0, 0.0), 0.0, JUNCTION, whole=True)
    assert d.candidate_id == 2 and not d.stop  # toward the bed, past the nearer table
    rules = RuleFollower(LanguageRulesConfig())
    at_table = rules.decide(whole, 0, [Landmark("table", np.array([0.5, 0.0]))], (0.0, 0.0), 0.0, JUNCTION, whole=True)
    assert not at_table.stop and "reached" in at_table.rationale  # the first landmark is not where it ends
    on = rules.decide(whole, 0, [Landmark("table", np.array([0.5, 0.0]))], (3.0, 0.0), 0.0, JUNCTION, whole=True)
    assert not on.stop and "no landmark ahead" in on.rationale  # it does not walk back to the table
    near_bed = rules.decide(whole, 0, [table, bed], (1.0, -3.0), 0.0, JUNCTION, whole=True)
    assert near_bed.stop and "last landmark 3/3 bed" in near_bed.rationale
    # without the flag the same sub-goal is an ordinary last step: it stops at the first label it knows
    assert RuleFollower(LanguageRulesConfig()).decide(whole, 0, [table, bed], (0.8, 3.5), 0.0, JUNCTION).stop


def test_check_stop_in_full_mode_waits_for_the_last_named_landmark():
    from evaltool.agent.decision import DecisionContext
    from evaltool.agent.task import TaskView

    goals = (sub("Walk past the table and stop by the bed.", ["table", "bed"], "walk"),)
    maker = DECISION_MAKERS.get("language-rules")(LanguageRulesConfig())
    state = NS(landmarks=[NS(label="table", plane=np.array([1.0, 0.0])), NS(label="bed", plane=np.array([6.0, 0.0]))],
               progress=None)

    def ctx(mode, at):
        task = TaskView("e", "s", goals[0].text, None, goals, mode)
        return DecisionContext(task=task, index=0, step=0, agent_plane=np.asarray(at, float), heading=0.0,
                               candidates=[], omap=None, state=state)

    assert maker.check_stop(ctx("subinstructions", (1.2, 0.0)))  # the first label near: an ordinary last step stops
    assert maker.check_stop(ctx("full", (1.2, 0.0))) is None
    assert "final landmark bed" in maker.check_stop(ctx("full", (5.5, 0.0)))


# --- by sight: the frame-recognition stand-in's sightings where M_S holds no entry --------------------
def looking(*seen):
    """``DecisionContext.sightings``: the given (label, bearing in degrees, size, age) sightings."""
    from evaltool.perception.frame_recognition import Sighting

    return tuple(Sighting(label, float(np.radians(deg)), size, age) for label, deg, size, age in seen)


STOP_AT_BED = [sub("Walk to the table.", ["table"], "walk", "to"), sub("Stop next to the bed.", ["bed"], "stop", "next to")]


@pytest.mark.parametrize("deg,expect", [(40.0, 3), (-40.0, 4), (0.0, 0)])
def test_a_landmark_seen_far_is_approached_along_its_bearing(deg, expect):
    d = RuleFollower(LanguageRulesConfig()).decide(STOP_AT_BED, 1, [], (0.0, 0.0), 0.0, JUNCTION,
                                                   sightings=looking(("bed", deg, 0.01, 0)))
    assert d.candidate_id == expect and not d.stop and "bed seen" in d.rationale


def test_a_landmark_seen_near_and_centred_in_the_latest_frame_stops_the_last_sub_goal():
    rules = RuleFollower(LanguageRulesConfig())
    assert rules.decide(STOP_AT_BED, 1, [], (0, 0), 0.0, JUNCTION, sightings=looking(("bed", 5.0, 0.2, 0))).stop
    # large but off to the side, or large only in an older frame: not yet
    for seen in (("bed", 35.0, 0.2, 0), ("bed", 5.0, 0.2, 1), ("bed", 5.0, 0.01, 0)):
        assert not rules.decide(STOP_AT_BED, 1, [], (0, 0), 0.0, JUNCTION, sightings=looking(seen)).stop


def test_a_reach_sub_goal_seen_near_completes_and_a_turn_takes_its_side():
    rules = RuleFollower(LanguageRulesConfig())
    d = rules.decide(STOP_AT_BED, 0, [], (0, 0), 0.0, JUNCTION, sightings=looking(("table", 0.0, 0.1, 0)))
    assert d.subinstruction_complete and not d.stop
    turn = [sub("Turn left at the couch.", ["couch"], "turn", "at", "left"), sub("Stop by the lamp.", ["lamp"], "stop", "by")]
    d = rules.decide(turn, 0, [], (0, 0), 0.0, JUNCTION, sightings=looking(("couch", 0.0, 0.1, 0)))
    assert d.candidate_id == 1 and d.subinstruction_complete


def test_the_next_landmark_in_view_completes_a_step_never_seen():
    d = RuleFollower(LanguageRulesConfig()).decide(STOP_AT_BED, 0, [], (0, 0), 0.0, JUNCTION,
                                                   sightings=looking(("bed", 10.0, 0.01, 2)))
    assert d.subinstruction_complete and d.candidate_id is None


def test_landmark_memory_comes_first():
    mem = [Landmark("bed", np.array([5.0, 0.0]))]
    seen = looking(("bed", -40.0, 0.3, 0))  # seen near on the right, but M_S knows where it is
    with_sight = RuleFollower(LanguageRulesConfig()).decide(STOP_AT_BED, 1, mem, (0, 0), 0.0, JUNCTION, sightings=seen)
    without = RuleFollower(LanguageRulesConfig()).decide(STOP_AT_BED, 1, mem, (0, 0), 0.0, JUNCTION)
    assert (with_sight.candidate_id, with_sight.stop, with_sight.rationale) == (without.candidate_id, without.stop, without.rationale)
    assert (without.candidate_id, without.stop) == (0, False)


def test_whole_instruction_by_sight_stops_only_at_the_last_named():
    whole = [sub("Walk past the table and stop by the bed.", ["table", "bed"], "walk")]
    rules = RuleFollower(LanguageRulesConfig())
    d = rules.decide(whole, 0, [], (0, 0), 0.0, JUNCTION, whole=True, sightings=looking(("table", 0.0, 0.3, 0)))
    assert not d.stop and rules.reached == 0
    d = rules.decide(whole, 0, [], (0, 0), 0.0, JUNCTION, whole=True, sightings=looking(("bed", 0.0, 0.3, 0)))
    assert d.stop


def test_check_stop_by_sight_and_the_vlm_fallback_reads_the_same_recognition():
    from evaltool.agent.decision import DecisionContext
    from evaltool.agent.task import TaskView
    from evaltool.perception.frame_recognition import FrameRecognitionConfig

    maker = DECISION_MAKERS.get("language-rules")(LanguageRulesConfig())
    task = TaskView("e", "s", "Walk to the table. Stop next to the bed.", None, tuple(STOP_AT_BED), "subinstructions")
    state = NS(landmarks=[], progress=NS(active=1))

    def ctx(seen):
        return DecisionContext(task=task, index=0, step=0, agent_plane=np.zeros(2), heading=0.0, candidates=[], omap=None,
                               state=state, sightings=looking(seen))

    assert "bed seen" in maker.check_stop(ctx(("bed", 3.0, 0.2, 0)))
    assert maker.check_stop(ctx(("bed", 3.0, 0.01, 0))) is None
    rules_cls, vlm_cls = DECISION_MAKERS.get("language-rules"), DECISION_MAKERS.get("vlm")
    assert rules_cls.recognition(LanguageRulesConfig()) == FrameRecognitionConfig()
    assert rules_cls.recognition(build_dataclass(LanguageRulesConfig, {"recognition": {"enabled": False}})) is None
    vlm_cfg = build_dataclass(vlm_cls.Config, {"dry_run": True, "client": {"model": "m"},
                                               "fallback_config": {"recognition": {"miss_rate": 0.5}}})
    assert vlm_cls.recognition(vlm_cfg).miss_rate == 0.5  # what its fallback reads
    assert DECISION_MAKERS.get("oracle").recognition(DECISION_MAKERS.get("oracle").Config()) is None


@pytest.mark.parametrize("field,value", [("near_size", 0.0), ("centred_deg", 0.0), ("approach_deg", 200.0), ("approach_step", -1.0)])
def test_by_sight_settings_are_validated(field, value):
    with pytest.raises(ConfigError, match=field):
        build_dataclass(LanguageRulesConfig, {field: value})
