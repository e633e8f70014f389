import json

import numpy as np
import pytest

from evaltool.errors import DataError
from evaltool.io.predictions import read_predictions


def write(tmp_path, name, obj):
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return p


def rec(p, stop=False, heading=0.0):
    return {"position": list(p), "heading": heading, "stop": stop}


def test_leaderboard_with_turns(tmp_path):
    p = write(tmp_path, "pred.json", {"3": [rec((0, 0, 0)), rec((0, 0, 0), heading=0.26), rec((0, 0, -0.25), stop=True)]})
    preds = read_predictions([p])
    t = preds.trajectories["3"]
    assert preds.formats[str(p)] == "leaderboard" and preds.key == "episode_id"
    assert t.stop_called and t.steps == 2
    np.testing.assert_allclose(t.headings, [0.0, 0.26, 0.0])
    assert len(t.unique_positions()) == 2


def test_dedup_variant_is_detected(tmp_path):
    p = write(tmp_path, "pred.json", {"3": [rec((0, 0, 0)), rec((0, 0, -0.25)), rec((0, 0, -0.5), stop=True)]})
    assert read_predictions([p]).formats[str(p)] == "leaderboard-dedup"


def test_no_stop_means_step_limit(tmp_path):
    p = write(tmp_path, "pred.json", {"3": [rec((0, 0, 0)), rec((0, 0, 0)), rec((0, 0, -0.25))]})
    assert not read_predictions([p]).trajectories["3"].stop_called


def test_rxr_jsonl(tmp_path):
    p = tmp_path / "pred.jsonl"
    p.write_text('{"instruction_id": 11, "path": [[0,0,0],[0,0,-1]]}\n\n{"instruction_id": "12", "path": [[0,0,0]]}\n')
    preds = read_predictions([p])
    assert preds.key == "instruction_id" and set(preds.trajectories) == {"11", "12"}
    assert preds.trajectories["11"].stop_called and preds.trajectories["11"].steps == 1


def test_merge_and_conflict(tmp_path):
    a = write(tmp_path, "a.json", {"1": [rec((0, 0, 0), stop=True)]})
    b = write(tmp_path, "b.json", {"2": [rec((0, 0, 0), stop=True)]})
    assert set(read_predictions([a, b]).trajectories) == {"1", "2"}
    c = write(tmp_path, "c.json", {"2": [rec((1, 0, 0), stop=True)]})
    with pytest.raises(DataError, match="c.json: record episode 2: prediction for 2 also in .*b.json"):
        read_predictions([b, c])


@pytest.mark.parametrize(
    "payload, message",
    [
        ({"1": []}, "episode 1: empty trajectory"),
        ({"1": [rec((0, 0, 0), stop=True), rec((0, 0, -1))]}, "stop=true at step 0 of 2"),
        ({"1": [{"position": [0, 0, float("inf")], "stop": True}]}, r"position\[0\]: non-finite"),
        ({"1": [{"position": [0, 0], "stop": True}]}, r"expected shape \(N, 3\)"),
        ({"1": [{"heading": 0.0}]}, "step 0: expected an object with a 'position'"),
        ({"1": [{"position": [0, 0, 0], "heading": float("nan"), "stop": True}]}, "heading"),
        ([1, 2], "expected a JSON object"),
        ({}, "no predictions"),
    ],
)
def test_bad_predictions(tmp_path, payload, message):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(payload))  # json.dumps writes NaN/Infinity tokens, which json.loads accepts
    with pytest.raises(DataError, match=message):
        read_predictions([p])


def test_duplicate_episode_keys_in_one_file(tmp_path):
    p = tmp_path / "dup.json"
    p.write_text('{"1": [{"position": [0,0,0], "stop": true}], "1": [{"position": [0,0,0], "stop": true}]}')
    with pytest.raises(DataError, match="dup.json: duplicate key '1'"):
        read_predictions([p])
