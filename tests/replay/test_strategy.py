"""Strategy files: validated like run configs; every bad input is one ConfigError naming the file."""

from __future__ import annotations

import pytest

from evaltool.errors import ConfigError
from evaltool.replay.strategy import check_labels, load_strategy


def _write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_strategy_file_names_the_run_config_components(tmp_path):
    s = load_strategy(_write(tmp_path, "label: frontier oracle\npolicy_config:\n  decision_maker: oracle\n"
                                       "  candidate_set: frontier\n  decision_maker_config: {stop_radius: 0.5}\n"))
    assert s.label == "frontier oracle" and s.sparsenav.candidate_set == "frontier"
    assert s.policy.maker_config.stop_radius == 0.5 and any("oracle" in x for x in s.stand_ins)
    assert load_strategy(_write(tmp_path, "", "empty.yaml")).label == "empty"  # defaults; label from the file name


@pytest.mark.parametrize("text, message", [
    ("polcy_config: {}\n", "unknown key 'polcy_config'"),
    ("policy_config: {candidate_sets: local}\n", "unknown key 'policy_config.candidate_sets'"),
    ("policy_config: {decision_maker: gpt}\n", "unknown decision maker 'gpt'"),
    ("policy_config: {candidate_set: everything}\n", "everything"),
    ("policy_config: {decision_maker: oracle, decision_maker_config: {stop_radius: -1}}\n", "stop_radius"),
    ("policy_config: {semantic_scope: galaxy}\n", "semantic_scope"),
    ("policy: reference\n", "a replay strategy runs sparsenav"),
    ("decisions: maybe\n", "expected bool"),
    ("- a\n- b\n", "expected a mapping"),
    ("label: [unclosed\n", "s.yaml"),
])
def test_bad_strategy_files_are_one_line_naming_the_file(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=message) as err:
        load_strategy(path)
    assert str(path) in err.value.format() and "\n" not in err.value.format()


def test_missing_file_and_repeated_labels(tmp_path):
    with pytest.raises(ConfigError, match="no such strategy file"):
        load_strategy(tmp_path / "none.yaml")
    a = load_strategy(_write(tmp_path, "label: x\n", "a.yaml"))
    b = load_strategy(_write(tmp_path, "label: x\n", "b.yaml"))
    with pytest.raises(ConfigError, match="label 'x' is used twice"):
        check_labels([a, b])
