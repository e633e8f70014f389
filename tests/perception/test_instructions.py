"""Instruction managers: the rules parser on real wording, progress and the look-ahead query."""

from __future__ import annotations

import pytest

from evaltool.agent.state import Progress
from evaltool.agent.truth import GroundTruth
from evaltool.data.episode import SubInstruction
from evaltool.errors import PerceptionError
from evaltool.perception.instruction_parser import parse_clause, split_clauses
from evaltool.perception.instructions import INSTRUCTION_MANAGERS, InstructionManager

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


@pytest.mark.parametrize(("text", "landmarks", "places"), [
    # a relative clause's verb is no landmark
    ("Walk through the doors that lead outside and stop by the grill.", ("grill",), ("door",)),
    ("Go to the room which has the piano.", ("piano",), ("room",)),
    # a post-head adjective or participle ends the noun
    ("Stop at the door nearest the piano.", ("piano",), ("door",)),
    ("Go through the hallway leading to the kitchen and stop at the fridge.", ("fridge",), ("hallway", "kitchen")),
    ("Walk to the lamp standing next to the bed.", ("lamp", "bed"), ()),
    # a group of things names the things
    ("Walk past a circle of chairs to the sofa.", ("chair", "sofa"), ()),
    ("Stop next to the row of lockers.", ("locker",), ()),
    # ordinals and numbers are modifiers, not words of the label
    ("Walk to the 6th seat.", ("seat",), ()),
    ("Pass the 3 chairs and stop 18 inches before the desk.", ("chair", "desk"), ()),
    # a noun-verb before the next verb's direction is that verb
    ("get to the couches turn right and wait by the lamp", ("couch", "lamp"), ()),
    # a motion verb's form as a noun or a modifier
    ("Walk past the bear and the exit sign.", ("bear", "exit sign"), ()),
    ("Walk past the winding staircase to the piano.", ("piano",), ("winding staircase",)),
    ("Walk past curved sofa.", ("curved sofa",), ()),
    # a bare object after a transitive verb
    ("Stop in doorway facing sink.", ("sink",), ("doorway",)),
    # an adjective of a direction, not a landmark
    ("Make an immediate right and stop at the lamp.", ("lamp",), ()),
    ("Stop right next to the bed.", ("bed",), ()),
    # split closed compounds and compound heads
    ("Wait by the fire place.", ("fireplace",), ()),
    ("Walk through the door way to the drum set.", ("drum set",), ("doorway",)),
    # a gerund after a relation is no noun
    ("Leave the roof by heading downstairs to the old dresser.", ("dresser",), ("roof",)),
    ("Stop before arriving at the table.", ("table",), ()),
])
def test_rules_labels_on_wording_classes(text, landmarks, places):
    got = [lab for g in RULES.decompose(text) for lab in g.landmarks]
    got_places = [p for g in RULES.decompose(text) for p in g.places]
    assert (tuple(got), tuple(got_places)) == (landmarks, places)


def test_verb_is_outside_noun_phrases_and_relations_read_their_meaning():
    (g,) = RULES.decompose("Advance until the tv stand.")
    assert (g.verb, g.landmarks) == ("advance", ("tv stand",))
    (g,) = RULES.decompose("Stand amid the chairs and the table.")
    assert (g.verb, g.relation, g.landmarks) == ("stand", "between", ("chair", "table"))
    assert parse_clause("stop in the vicinity of the sink").relation == "near"
    assert parse_clause("stop in the vicinity of the sink").landmarks == ("sink",)
    assert parse_clause("walk alongside the counter").relation == "alongside"
