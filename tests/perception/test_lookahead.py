"""The ``rules`` manager's look-ahead as a named option (``instruction_manager_config: {lookahead: ...}``):
the query, the loop's transition join, the manifest, the ablation vocabulary and its bad input."""

from __future__ import annotations

import pytest

from evaltool.agent.policy import make_policy
from evaltool.agent.state import Progress
from evaltool.errors import ConfigError
from evaltool.perception.instructions import INSTRUCTION_MANAGERS, RulesManagerConfig
from evaltool.perception.progress import SubGoal

RULES = INSTRUCTION_MANAGERS.get("rules")()
PAPER = INSTRUCTION_MANAGERS.get("rules")(RulesManagerConfig(lookahead=False))
TEXT = "Walk past the couch. Turn left at the lamp. Stop next to the bed."


def test_without_lookahead_the_query_is_the_active_sub_goal_only():
    # the paper's Q_i = Landmark(s_i): no next landmark, also where the active sub-goal names none
    goals = PAPER.decompose(TEXT)
    p = PAPER.start(goals)
    assert RULES.query(goals, p) == ("couch", "lamp")
    assert PAPER.query(goals, p) == ("couch",) and PAPER.query(goals, p, lookahead=True) == ("couch",)
    assert PAPER.query(goals, p.advance()) == ("lamp",) and PAPER.query(goals, Progress(3, 3)) == ()
    assert not PAPER.joins_at_transition and RULES.joins_at_transition  # the loop's transition join too
    bare = (SubGoal("turn left"), *goals)
    assert PAPER.query(bare, PAPER.start(bare)) == () and RULES.query(bare, RULES.start(bare)) == ("couch",)
    assert PAPER.active_labels(goals, p) == ("couch",) == RULES.active_labels(goals, p)  # relevance: the same


def test_the_option_is_in_the_policy_description_and_the_run_identity():
    on = make_policy("sparsenav", {"instruction_manager": "rules"})
    off = make_policy("sparsenav", {"instruction_manager": "rules", "instruction_manager_config": {"lookahead": False}})
    assert on.describe()["config"]["instruction_manager_config"] == {"lookahead": True}  # the default, resolved
    assert off.describe()["config"]["instruction_manager_config"] == {"lookahead": False}
    assert off.manager_config.lookahead is False
    annotated = make_policy("sparsenav", {"instruction_manager": "annotated"})
    assert annotated.describe()["config"]["instruction_manager_config"] is None


def test_the_option_resolves_through_the_instruction_manager_registry():
    from evaltool.agent.sparsenav import SparseNavConfig
    from evaltool.errors import ConfigError
    from evaltool.perception.instructions import INSTRUCTION_MANAGERS
    from evaltool.registry import field_registry

    assert field_registry(SparseNavConfig, "instruction_manager") is INSTRUCTION_MANAGERS
    spec = INSTRUCTION_MANAGERS.spec("rules", {"lookahead": False}, where="policy_config.instruction_manager_config")
    assert spec.config.lookahead is False
    with pytest.raises(ConfigError, match="instruction_manager_config: expected a mapping"):
        INSTRUCTION_MANAGERS.spec("rules", True, where="policy_config.instruction_manager_config")


def test_the_packaged_table_has_the_paper_query_row_beside_ours():
    from evaltool.ablate.suite import load_tables, resolve_row

    (table,) = load_tables(["instruction_memory"])
    rows = {r.name: r for r in table.rows}
    paper = rows["+ landmark memory, paper query (no look-ahead)"]
    assert paper.set == {"instruction_manager_config": {"lookahead": False}} and table.default == "+ landmark memory"
    spec = resolve_row(table, paper, table.splits[0], limit=2)
    assert spec.config.policy_config["instruction_manager_config"] == {"lookahead": False}
    assert spec.config.policy_config["instruction_manager"] == "rules"


@pytest.mark.bad_input("inputs", "library")
@pytest.mark.parametrize("raw, needle", [
    ({"lookahead": "yes"}, "policy_config.instruction_manager_config.lookahead = 'yes': expected bool"),
    ({"lookahead": 1}, "policy_config.instruction_manager_config.lookahead = 1: expected bool"),
    ({"lookahead": None}, "policy_config.instruction_manager_config.lookahead = None: expected bool"),
    ({"look_ahead": False}, "unknown key 'policy_config.instruction_manager_config.look_ahead'; valid keys: lookahead"),
    (True, "policy_config.instruction_manager_config: expected a mapping"),
])
def test_bad_lookahead_settings_are_refused_with_the_key(raw, needle):
    with pytest.raises(ConfigError) as exc:
        make_policy("sparsenav", {"instruction_manager": "rules", "instruction_manager_config": raw})
    assert needle in str(exc.value)


@pytest.mark.bad_input("inputs", "library")
def test_a_manager_without_settings_refuses_lookahead():
    with pytest.raises(ConfigError, match="instruction manager 'annotated' takes no settings"):
        make_policy("sparsenav", {"instruction_manager": "annotated", "instruction_manager_config": {"lookahead": False}})


def test_direct_construction_checks_the_type():
    with pytest.raises(ConfigError, match="lookahead = 'no': expected true or false"):
        RulesManagerConfig(lookahead="no")
