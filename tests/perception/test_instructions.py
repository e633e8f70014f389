"""Instruction managers: the rules parser on real wording, progress and the look-ahead query."""

from __future__ import annotations

import pytest

from evaltool.agent.state import Progress
from evaltool.agent.truth import GroundTruth
from evaltool.data.episode import SubInstruction
from evaltool.errors import PerceptionError
from evaltool.perception.instructions import (
    INSTRUCTION_MANAGERS,
    InstructionManager,
    parse_clause,
    split_clauses,
)

RULES = INSTRUCTION_MANAGERS.get("rules")()


def test_between_gives_both_labels_as_one_query():
    (g,) = RULES.decompose("turn left in between the couches and the kitchen counter")
    assert g.landmarks == ("couch", "kitchen counter")
    assert (g.verb, g.relation, g.direction) == ("turn", "in between", "left")


def test_r2r_wording_splits_into_ordered_steps():
    text = ("Walk out of the bathroom and turn left. Walk down the hallway and stop at the top of the stairs. "
            "Walk past the dining room table and chairs, then go into the kitchen. Stop next to the fridge.")
    assert split_clauses(text)[:4] == ["Walk out of the bathroom", "turn left", "Walk down the hallway",
                                       "stop at the top of the stairs"]
    goals = RULES.decompose(text)  # a clause without an object joins the next clause of its sentence
    assert [g.verb for g in goals] == ["walk", "walk", "walk", "go", "stop"]
    assert goals[0].text == "Walk out of the bathroom and turn left" and goals[0].direction == "left"
    assert goals[1].places == ("hallway", "stairs") and goals[1].landmarks == ()  # top of the stairs -> stairs
    assert goals[2].landmarks == ("dining room table", "chair") and goals[2].relation == "past"
    assert goals[3].places == ("kitchen",) and goals[4].landmarks == ("fridge",)


def test_rxr_wording_drops_colours_and_sides():
    goals = RULES.decompose("Now walk past the light brown couch on your left, then come to a stop beside the grey bed.")
    assert [g.landmarks for g in goals] == [("couch",), ("bed",)]
    assert goals[1].relation == "beside"


def test_clause_split_keeps_noun_verbs_inside_a_phrase():
    assert split_clauses("Walk to the tv stand and stop.") == ["Walk to the tv stand", "stop"]
    assert parse_clause("walk to the tv stand").landmarks == ("tv stand",)


@pytest.mark.parametrize("text", ["", "   \n", None, 3])
def test_empty_instruction_is_one_clear_error(text):
    with pytest.raises(PerceptionError, match="instruction text is empty"):
        RULES.decompose(text)
    with pytest.raises(PerceptionError, match="instruction text is empty"):
        INSTRUCTION_MANAGERS.get("annotated")().decompose(text)


def test_progress_query_and_lookahead():
    goals = RULES.decompose("Walk past the couch. Turn left. Stop next to the bed.")
    p = InstructionManager.start(goals)
    assert InstructionManager.query(goals, p) == ("couch",)
    assert InstructionManager.query(goals, p, lookahead=True) == ("couch", "bed")  # joins, no advance
    p = p.advance()
    assert InstructionManager.query(goals, p) == ("bed",)  # no landmark here: the next one's
    items = InstructionManager.items(goals, p)
    assert [len(items[k]) for k in ("completed", "current", "upcoming")] == [1, 1, 1]
    assert InstructionManager.query(goals, Progress(3, 3)) == ()
    (full,) = InstructionManager.full("x", goals)
    assert full.landmarks == ("couch", "bed")


def test_annotated_reads_gold_through_the_handle_only():
    gold = (SubInstruction("Walk to the sink.", ("sink",), ("4",)), SubInstruction("Stop by the oven.", ("oven",), ("7",)))
    m = INSTRUCTION_MANAGERS.get("annotated")()
    assert m.privileged and m.stand_ins
    goals = m.decompose("Walk to the sink. Stop by the oven.", GroundTruth({}, gold, None))
    assert [g.landmarks for g in goals] == [("sink",), ("oven",)]
    with pytest.raises(PerceptionError, match="needs the benchmark's gold sub-instructions"):
        m.decompose("Walk to the sink.", None)
    assert not INSTRUCTION_MANAGERS.get("rules").privileged


def test_rules_query_always_looks_one_landmark_ahead():
    # a parsed split is finer than a follower's steps: the next landmark is searched with the active one
    goals = RULES.decompose("Walk past the couch. Turn left at the lamp. Stop next to the bed.")
    p = RULES.start(goals)
    assert RULES.query(goals, p) == ("couch", "lamp")
    assert RULES.query(goals, p.advance().advance()) == ("bed",)  # the last sub-goal: nothing ahead
    assert RULES.query(goals, Progress(3, 3)) == ()
    assert InstructionManager.query(goals, p) == ("couch",)  # the shared logic is unchanged
