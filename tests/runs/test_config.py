"""Run configs: defaults < YAML file < command line, validated against the dataclasses."""

from __future__ import annotations

import pytest

from evaltool.errors import ConfigError
from evaltool.runs.config import RunConfig, load_run_config


def test_precedence_defaults_file_command_line(tmp_path):
    f = tmp_path / "run.yaml"
    f.write_text("policy: sparsenav-oracle\nlimit: 5\nepisodes: [3, 7]\nrecord: {observation_every: 4}\n"
                 "policy_config: {candidate_set: local}\n")
    cfg = load_run_config(f, {"limit": 2, "policy": None, "record": {"enabled": True}})
    assert cfg.policy == "sparsenav-oracle"  # file (the command line gave None)
    assert cfg.limit == 2  # command line
    assert cfg.episodes == ("3", "7")
    assert cfg.record.enabled and cfg.record.observation_every == 4  # merged
    assert cfg.split == RunConfig().split  # default
    assert cfg.policy_mapping() == {"candidate_set": "local"}
    assert load_run_config(None, {"candidates": "frontier"}).policy_mapping() == {"candidate_set": "frontier"}
    assert load_run_config(None, {"episodes": "4, 9"}).episodes == ("4", "9")


@pytest.mark.parametrize(("text", "match"), [
    ("polcy: reference\n", "unknown key 'polcy'"),
    ("limit: many\n", "limit = 'many': expected int"),
    ("record: {observation_every: -1}\n", "observation_every"),
    ("record: {rgb: yes please}\n", "record.rgb"),
    ("- a\n- b\n", "expected a mapping"),
])
def test_bad_files_name_the_file_and_key(tmp_path, text, match):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_run_config(f)
    assert str(f) in str(err.value)
