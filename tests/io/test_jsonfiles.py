"""The one JSON reader: duplicate keys at any depth, with the object's position; the limits that
would otherwise be a traceback."""

from __future__ import annotations

import json

import pytest

from evaltool.errors import DataError
from evaltool.io.jsonfiles import DuplicateKeyError, load_json, load_json_lines, loads, write_json


@pytest.mark.bad_input("inputs", "library")
def test_a_nested_duplicate_names_its_object(tmp_path):
    p = tmp_path / "a.json"
    p.write_text('{"1": [{"position": [0, 0, 0], "stop": false},\n       {"position": [1, 0, 0], "stop": false, "stop": true}]}')
    with pytest.raises(DataError) as info:
        load_json(p)
    assert info.value.message == "duplicate key 'stop' in the object at line 2 column 8 (JSON keeps only the last)"


def test_loads_raises_a_decode_error_for_duplicates():
    with pytest.raises(json.JSONDecodeError) as info:
        loads('{"a": 1, "a": 2}')
    assert isinstance(info.value, DuplicateKeyError) and info.value.key == "a" and info.value.pos == 0


@pytest.mark.bad_input("inputs", "library")
def test_a_duplicate_in_a_json_lines_file_names_the_line(tmp_path):
    p = tmp_path / "rows.jsonl"
    p.write_text('{"episode_id": "1"}\n{"episode_id": "2", "episode_id": "3"}\n')
    with pytest.raises(DataError, match=r"rows.jsonl: line 2: duplicate key 'episode_id'"):
        load_json_lines(p)


def test_gzipped_json_round_trips_byte_identically(tmp_path):
    a = write_json(tmp_path / "a.json.gz", {"x": [1, 2]})
    first = a.read_bytes()
    write_json(a, {"x": [1, 2]})
    assert a.read_bytes() == first and load_json(a) == {"x": [1, 2]}


def test_same_keys_in_sibling_objects_are_not_duplicates():
    assert loads('[{"a": 1}, {"a": 2}]') == [{"a": 1}, {"a": 2}]
