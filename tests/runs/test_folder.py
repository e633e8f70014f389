"""The run folder: nothing lost without a manifest, resume keeps finished episodes, listed files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evaltool.data.trajectory import Trajectory
from evaltool.errors import ConfigError
from evaltool.io.run_files import listed_files
from evaltool.runs.folder import RunFolder


def _traj(eid: str) -> Trajectory:
    return Trajectory(eid, np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.1]]), True, headings=np.array([0.0, 0.1]),
                      num_actions=1, distance_to_goal=np.array([3.0, 2.75]))


def _write(root, ids, chash="h1"):
    f = RunFolder.open(root, config_hash=chash)
    for eid in ids:
        f.add_prediction(eid, _traj(eid))
        f.add_row({"episode_id": eid, "status": "ok", "sr": 1.0})
    f.write_manifest({"status": "running"})
    f.close()
    return f


def test_folder_without_manifest_is_not_wiped(tmp_path):
    root = tmp_path / "run"
    _write(root, ["1", "2"])
    (root / "manifest.json").unlink()
    (root / "notes.txt").write_text("mine")
    before = (root / "per_episode.jsonl").read_text()
    with pytest.raises(ConfigError, match="no manifest.json: not treated as empty"):
        RunFolder(root)
    assert (root / "per_episode.jsonl").read_text() == before
    RunFolder(root, overwrite=True).close()
    assert (root / "notes.txt").read_text() == "mine"  # only a run's own files are removed
    assert (root / "per_episode.jsonl").read_text() == ""


def test_resume_keeps_finished_episodes_and_drops_a_torn_line(tmp_path):
    root = tmp_path / "run"
    _write(root, ["1", "2"])
    with open(root / "per_episode.jsonl", "a") as f:
        f.write('{"episode_id": "3", "sta')  # kill -9 during the write
    with open(root / "trajectories.jsonl", "a") as f:
        f.write(json.dumps({"episode_id": "4"}) + "\n")  # a trajectory whose row never came
    f = RunFolder.open(root, config_hash="h1")
    assert sorted(f.resumed) == ["1", "2"] and sorted(f.trajectories()) == ["1", "2"]
    assert np.array_equal(f.trajectories()["1"].distance_to_goal, [3.0, 2.75])
    assert set(json.loads((root / "predictions.json").read_text())) == {"1", "2"}
    f.close()
    assert len((root / "per_episode.jsonl").read_text().splitlines()) == 2


def test_other_config_refused_unless_forced(tmp_path):
    root = tmp_path / "run"
    _write(root, ["1"])
    with pytest.raises(ConfigError, match="another config"):
        RunFolder.open(root, config_hash="h2")
    f = RunFolder.open(root, config_hash="h2", overwrite=True)
    assert not f.resumed
    f.close()


def test_manifest_lists_the_files(tmp_path):
    root = tmp_path / "run"
    f = RunFolder.open(root, config_hash="h1")
    f.add_log("7")
    f.write_manifest({})
    f.close()
    assert listed_files(root) == ["episodes/7.mcap", "manifest.json", "per_episode.jsonl", "trajectories.jsonl"]
