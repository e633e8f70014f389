"""The decision parser fed what chat models return for the decision prompt."""

from __future__ import annotations

import pytest

from evaltool.agent.vlm.prompts import load_prompt
from evaltool.agent.vlm.reply import ReplyError, parse_decision, parse_steps, parse_trigger

IDS = [0, 1, 2, 3]

# (what a model returned, the parsed (candidate, stop, subinstruction_done, rationale)); none costs a repair
ACCEPTED = [
    ('{"candidate": 2, "rationale": "The door is ahead.", "subinstruction_done": false, "stop": false}',
     (2, False, False, "The door is ahead.")),
    ('```json\n{"candidate": 1, "rationale": "Turn left toward the couch.", "subinstruction_done": true, "stop": false}\n```',
     (1, False, True, "Turn left toward the couch.")),
    ('I will go toward the kitchen.\n{"candidate": 3, "rationale": "Kitchen ahead.", "subinstruction_done": false, '
     '"stop": false}\nThis follows the instruction.', (3, False, False, "Kitchen ahead.")),
    # the shape the old prompt invited: every brace doubled
    ('{{"candidate": 0, "rationale": "Hallway.", "subinstruction_done": false, "stop": false}}',
     (0, False, False, "Hallway.")),
    ('{"candidate": null, "rationale": "At the bed.", "subinstruction_done": true, "stop": true}',
     (None, True, True, "At the bed.")),
    # stop wins over a candidate given with it; an id as text; booleans as text
    ('{"candidate": 2, "rationale": "Here.", "subinstruction_done": false, "stop": true}', (None, True, False, "Here.")),
    ('{"candidate": "1", "rationale": "r", "subinstruction_done": "true", "stop": "false"}', (1, False, True, "r")),
]


@pytest.mark.parametrize("text, expected", ACCEPTED, ids=["bare", "fence", "prose", "doubled-braces", "null-stop",
                                                         "stop-with-candidate", "text-values"])
def test_reply_shapes_parse_without_a_repair(text, expected):
    r = parse_decision(text, IDS)
    assert (r.candidate, r.stop, r.subinstruction_done, r.rationale) == expected


@pytest.mark.parametrize("text, problem", [
    ("I would go left.", "no JSON object found"),
    ("{'candidate': 1, 'stop': False}", "no JSON object found"),  # a Python dict, not JSON
    ('{"candidate": 9, "stop": false}', "candidate 9 is not offered; the candidate ids are [0, 1, 2, 3]"),
    ('{"candidate": null, "stop": false}', '"candidate" is null but "stop" is false'),
    ('{"candidate": "left", "stop": false}', '"candidate" must be an integer id'),
    ('{"candidate": 1.5, "stop": false}', '"candidate" must be an integer id'),
    ('{"candidate": true, "stop": false}', '"candidate" must be an integer id'),
    ('{"candidate": 1, "stop": "maybe"}', '"stop" must be true or false'),
    ('{"candidate": 1, "rationale": "cut off', "no JSON object found"),  # a reply cut at max_tokens
])
def test_replies_that_cost_a_repair(text, problem):
    with pytest.raises(ReplyError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        parse_decision(text, IDS)


def test_the_examples_the_prompts_give_are_valid_replies():
    """A model that copies a prompt's example gets a usable reply, not a repair."""
    from evaltool.agent.vlm.reply import extract_json

    def example(name):
        system = load_prompt(name).system
        return system[system.index("{", system.index("For example")):]

    assert parse_decision(example("decision"), [3]).candidate == 3
    assert parse_trigger(example("trigger"), ["sofa"]).labels == ("sofa",)
    assert [t for t, _ in parse_steps(example("instructions"))] == ["Walk past the sofa", "stop at the door"]
    assert extract_json(example("decision")) == {"candidate": 3, "rationale": "The hallway ahead leads toward the kitchen.",
                                                 "subinstruction_done": False, "stop": False}
