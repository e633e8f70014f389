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


def test_stop_must_be_a_boolean(tmp_path):
    p = write(tmp_path, "pred.json", {"1": [rec((0, 0, 0)), {"position": [0, 0, -1], "stop": "false"}]})
    with pytest.raises(DataError, match="episode 1: step 1: 'stop' must be true or false"):
        read_predictions([p])


def test_fast_and_per_episode_readers_agree(tmp_path):
    rng = np.random.default_rng(0)
    payload = {}
    for k in range(30):
        n = int(rng.integers(1, 12))
        pts = np.round(rng.normal(size=(n, 3)), 2)
        pts[1::3] = pts[0::3][: len(pts[1::3])]  # some repeats, as turns make
        payload[str(k)] = [rec(p, stop=(i == n - 1 and k % 3 > 0), heading=float(i)) for i, p in enumerate(pts)]
    fast = read_predictions([write(tmp_path, "a.json", payload)]).trajectories
    payload["0"][0].pop("heading")  # one record without heading sends the file down the per-episode path
    slow = read_predictions([write(tmp_path, "b.json", payload)]).trajectories
    for k, t in fast.items():
        np.testing.assert_array_equal(t.positions, slow[k].positions)
        assert t.stop_called == slow[k].stop_called == (k != "0" and int(k) % 3 > 0)
        assert t.steps == slow[k].steps
    assert slow["0"].headings is None and fast["1"].headings is not None


def test_duplicate_keys_in_a_pretty_printed_file(tmp_path):
    p = tmp_path / "dup.json"
    p.write_text('{\n  "1": [\n    {"position": [0, 0, 0], "stop": true}\n  ],\n  "1": [\n    {"position": [0, 0, 0], "stop": true}\n  ]\n}')
    with pytest.raises(DataError, match="duplicate key '1'"):
        read_predictions([p])
