import numpy as np
import pytest

from evaltool.errors import SimulationError
from evaltool.replay import ReplayEnv
from tests.logs.test_scoring import record


def test_replay_steps_through_logged_frames_and_counts_costs(tmp_path):
    record(tmp_path / "e.mcap", "5", n=4)
    env = ReplayEnv(tmp_path / "e.mcap")
    obs = env.reset()
    seen = [obs.timestamp_ns]
    masks = []
    while not env.done:
        obs = env.step("FORWARD")
        seen.append(obs.timestamp_ns)
        # a stand-in perception component: threshold the depth (really runs on the replayed frame)
        masks.append(env.meter.call("near_mask", lambda o, d: o.depth < d, obs, 0.8))
    assert seen == [0, 100_000_000, 200_000_000, 300_000_000]
    assert env.meter.summary()["near_mask"]["calls"] == 3
    assert env.meter.summary()["near_mask"]["pixels"] == 3 * 24 * 32  # RGB 32x24 per call
    assert masks[0].dtype == bool and masks[0].sum() > 0
    assert [d["cache_key"] for d in env.logged_decisions()] == ["c1", "c2", "c3"]
    with pytest.raises(SimulationError, match="after the last of 4 frames"):
        env.step()
    assert env.episode.episode_id == "5" and np.isfinite(obs.depth).all()
    env.close()


def test_replay_of_a_trajectory_only_log_is_refused(tmp_path):
    record(tmp_path / "e.mcap", "5", record_depth=False)
    with ReplayEnv(tmp_path / "e.mcap") as env, pytest.raises(SimulationError, match="no observation"):
        env.reset()
