import gzip
import json

import numpy as np
import pytest

from evaltool.errors import DataError
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt, split_from_filename, write_episodes, write_gt
from tests.factories import make_episode


def r2r(shared_data, split="val_unseen"):
    base = shared_data / "r2r_ce" / split
    return base / f"{split}.json.gz", base / f"{split}_gt.json.gz"


def test_reads_real_val_unseen_with_gt(shared_data):
    ep_path, gt_path = r2r(shared_data)
    episodes = read_episodes(ep_path)
    assert len(episodes) == 1839
    assert len({e.scan for e in episodes}) == 11
    first = episodes[0]
    assert first.episode_id == "1" and first.split == "val_unseen"
    assert first.scene_id == "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb" and first.scan == "zsNo4HB9uLZ"
    np.testing.assert_allclose(first.goal_positions[0], first.reference_path[-1])
    gt = read_gt(gt_path)
    episodes = attach_gt(episodes, gt, gt_path=gt_path)
    assert all(len(e.gt_locations) == gt[e.episode_id]["forward_steps"] + 1 for e in episodes)
    assert len(read_episodes(r2r(shared_data, "val_seen")[0])) == 778


def test_gt_from_another_split_is_refused(shared_data):
    ep_path, _ = r2r(shared_data)
    _, other_gt = r2r(shared_data, "val_seen")
    with pytest.raises(DataError, match="another split"):
        attach_gt(read_episodes(ep_path), read_gt(other_gt), gt_path=other_gt)


def test_gt_that_does_not_start_at_the_start_is_refused(tmp_path):
    ep = make_episode("5")
    write_gt(tmp_path / "gt.json", {"5": {"locations": [[1, 0, 0], [0, 0, -1]], "actions": [1, 0]}})
    with pytest.raises(DataError, match="episode 5.*another split or dataset version"):
        attach_gt([ep], read_gt(tmp_path / "gt.json"), gt_path=tmp_path / "gt.json")


def test_round_trip_with_extension_fields(tmp_path):
    from dataclasses import replace

    from evaltool.data.episode import Instruction, LandmarkAnnotation, SubInstruction

    ep = replace(
        make_episode("7"),
        split="train",
        instruction=Instruction(text="go", instruction_id="77", language="en-US", annotator_id="3", edit_distance=0.1),
        sub_instructions=(SubInstruction("walk past the couch", ("couch",), ("12",)),),
        landmarks=(LandmarkAnnotation("12", "couch", np.array([1.0, 0.0, -2.0]), np.array([2.0, 0.9, 1.0])),),
    )
    path = write_episodes(tmp_path / "train.json.gz", [ep])
    back = read_episodes(path)[0]
    assert back.split == "train" and back.instruction.instruction_id == "77" and back.instruction.language == "en-US"
    assert back.sub_instructions[0].landmarks == ("couch",) and back.sub_instructions[0].landmark_ids == ("12",)
    np.testing.assert_allclose(back.landmarks[0].center, [1, 0, -2])


def test_split_names_from_files():
    assert split_from_filename("val_unseen.json.gz") == "val_unseen"
    assert split_from_filename("val_unseen_gt.json.gz") == "val_unseen"
    assert split_from_filename("val_unseen_guide_gt.json.gz") == "val_unseen"


def _episode_file(tmp_path, records, name="val.json"):
    p = tmp_path / name
    p.write_text(json.dumps({"episodes": records}))
    return p


def _raw(eid=1, **over):
    rec = {"episode_id": eid, "scene_id": "mp3d/a/a.glb", "start_position": [0, 0, 0], "start_rotation": [0, 0, 0, 1],
           "goals": [{"position": [0, 0, -5], "radius": 3.0}], "instruction": {"instruction_text": "go"},
           "reference_path": [[0, 0, 0], [0, 0, -5]]}
    rec.update(over)
    return rec


@pytest.mark.parametrize(
    "records, message",
    [
        ([_raw(1), _raw(1)], "duplicate episode id"),
        ([_raw(1, start_position=[0, float("nan"), 0])], "episode 1: start_position: non-finite"),
        ([_raw(1, start_position=[0, 0])], "expected 3 numbers"),
        ([_raw(1, goals=[])], "'goals' is empty"),
        ([_raw(1, start_rotation=[0, 0, 0, 2])], "quaternion norm"),
        ([{k: v for k, v in _raw(1).items() if k != "scene_id"}], "missing field 'scene_id'"),
        ([], "no episodes"),
    ],
)
def test_bad_episode_files(tmp_path, records, message):
    with pytest.raises(DataError, match=message) as info:
        read_episodes(_episode_file(tmp_path, records))
    assert "val.json" in str(info.value)


def test_truncated_gzip_and_bad_json(tmp_path):
    data = gzip.compress(json.dumps({"episodes": [_raw(1)] * 50}).encode())
    trunc = tmp_path / "t.json.gz"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match="t.json.gz: truncated gzip"):
        read_episodes(trunc)
    bad = tmp_path / "b.json"
    bad.write_text('{"episodes": [1, 2')
    with pytest.raises(DataError, match=r"b.json: invalid JSON at line 1 column \d+"):
        read_episodes(bad)
    with pytest.raises(DataError, match="file not found"):
        read_episodes(tmp_path / "missing.json")


def test_gt_forward_steps_must_match_locations(tmp_path):
    p = tmp_path / "gt.json"
    p.write_text(json.dumps({"1": {"locations": [[0, 0, 0], [0, 0, 1]], "actions": [1, 0], "forward_steps": 3}}))
    with pytest.raises(DataError, match="episode 1: forward_steps=3 but 2 locations"):
        read_gt(p)
