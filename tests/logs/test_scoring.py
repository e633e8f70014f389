import numpy as np
import pytest

from evaltool.errors import LogError
from evaltool.logs.recorder import EpisodeRecorder, RecorderConfig
from evaltool.logs.scoring import load_run_dir
from evaltool.logs.writer import LogConfig

from .conftest import make_episode, make_observation


def record(path, eid, n=4, **cfg):
    ep = make_episode(eid)
    with EpisodeRecorder(path, ep, RecorderConfig(log=LogConfig(rgb_format="png"), **cfg)) as rec:
        rec.on_step([1.0, 0.0, 2.0], 0.0, None, 4.0)
        rec.on_observation(make_observation(0), 0)
        for k in range(1, n):
            action = 0 if k == n - 1 else 1
            rec.on_step([1.0, 0.0, 2.0 - 0.25 * k], 0.0, action, 4.0 - 0.25 * k)
            rec.on_observation(make_observation(k), k)
            rec.on_decision(k, "forward", cache_key=f"c{k}")
    return ep


def test_load_run_dir_reads_every_log(tmp_path):
    record(tmp_path / "a" / "ep1.mcap", "1")
    record(tmp_path / "ep2.mcap", "2", n=3, record_depth=False)
    episodes, trajs = load_run_dir(tmp_path)
    assert sorted(e.episode_id for e in episodes) == ["1", "2"]
    t1 = trajs["1"]
    np.testing.assert_allclose(t1.positions[:, 2], [2.0, 1.75, 1.5, 1.25])
    np.testing.assert_allclose(t1.distance_to_goal, [4.0, 3.75, 3.5, 3.25])
    assert t1.stop_called and t1.num_actions == 3
    np.testing.assert_array_equal(t1.extras["timestamp_ns"], [0, 100_000_000, 200_000_000, 300_000_000])
    assert len(trajs["2"].positions) == 3
    np.testing.assert_array_equal(episodes[0].gt_locations, make_episode().gt_locations)


def test_duplicate_episode_and_empty_folder(tmp_path):
    with pytest.raises(LogError, match="no \\*.mcap episode logs"):
        load_run_dir(tmp_path)
    record(tmp_path / "x.mcap", "1")
    record(tmp_path / "y.mcap", "1")
    with pytest.raises(LogError, match="episode 1 is logged twice"):
        load_run_dir(tmp_path)


def test_recorder_names_actions_and_times(tmp_path):
    from evaltool.logs.reader import EpisodeLogReader

    record(tmp_path / "e.mcap", "9")
    with EpisodeLogReader(tmp_path / "e.mcap") as r:
        steps = r.steps()
        assert [s["action"] for s in steps] == [None, "FORWARD", "FORWARD", "STOP"]
        assert [d["step_index"] for d in r.decisions()] == [1, 2, 3]
        assert [o.timestamp_ns for o in r.observations()] == [0, 100_000_000, 200_000_000, 300_000_000]
