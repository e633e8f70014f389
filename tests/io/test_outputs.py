"""The output rule (evaltool.io.outputs): never an input, never a folder for a file, never someone else's file."""

from __future__ import annotations

import json
import os

import pytest

from evaltool.errors import ConfigError
from evaltool.io.outputs import check_output_dir, check_output_file, is_episode_log, is_per_episode_jsonl


def test_a_hard_link_or_relative_spelling_of_an_input_is_the_input(tmp_path, monkeypatch):
    src = tmp_path / "preds.json"
    src.write_text("{}")
    os.link(src, tmp_path / "alias.json")
    with pytest.raises(ConfigError, match="also an input"):
        check_output_file(tmp_path / "alias.json", inputs=[src], overwrite=True)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="also an input"):
        check_output_file("./sub/../preds.json", inputs=[src], overwrite=True)


def test_inside_an_input_folder_is_refused_but_beside_it_is_not(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    with pytest.raises(ConfigError, match="also an input"):
        check_output_file(bag / "new.mcap", inputs=[bag])
    assert check_output_file(tmp_path / "bag.mcap", inputs=[bag]) == tmp_path / "bag.mcap"
    (tmp_path / "f").write_text("x")
    with pytest.raises(ConfigError, match="existing file"):
        check_output_dir(tmp_path / "f")


def test_what_counts_as_ours(tmp_path):
    rows = tmp_path / "rows.jsonl"
    rows.write_text(json.dumps({"episode_id": "1", "sr": 1.0, "ne": None}) + "\n")
    assert is_per_episode_jsonl(rows)
    rows.write_text(json.dumps({"episode_id": "1", "status": "ok"}) + "\n")  # a run folder's rows: not score's
    assert not is_per_episode_jsonl(rows)
    rows.write_text("notes\n")
    assert not is_per_episode_jsonl(rows)
    log = tmp_path / "x.mcap"
    log.write_bytes(b"\x89MCAP0\r\n\x01\x00\x00\x00ros2")
    assert not is_episode_log(log)
    log.write_bytes(b"\x89MCAP0\r\n\x01\x00\x00\x00\x10\x00\x00\x00evaltool.episode")
    assert is_episode_log(log)
