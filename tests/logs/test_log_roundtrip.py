import json

import numpy as np
import pytest

from evaltool.errors import ConfigError, LogError
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.writer import EpisodeLogWriter, LogConfig

from .conftest import make_observation


def write_log(path, episode, n=5, config=None):
    with EpisodeLogWriter(path, config or LogConfig(rgb_format="png", chunk_size_bytes=4096, small_batch_bytes=2048)) as w:
        w.write_episode(episode)
        for i in range(n):
            t = i * 100_000_000
            w.write_step(t, i, [1.0, 0.0, 2.0 - 0.25 * i], 0.1 * i, None if i == 0 else "FORWARD", stop=i == n - 1, distance_to_goal=5.0 - i)
            w.write_observation(make_observation(i), t)
            w.write_candidates(t, i, [{"id": 0, "kind": "frontier", "position": [1, 0, 1]}])
            w.write_decision(t, i, 0, f"rationale {i}", cache_key=f"k{i}", stop=i == n - 1)
            w.write_trigger(t, i, "subinstruction", i % 2 == 0, ["couch"], "visible")
            w.write_segmentation(t, i, "oracle", ["couch"], 768, 1, 0.001)
            w.write_progress(t, i, 0, [False], ["couch"])
        w.write_landmarks(t, [{"id": 3, "label": "couch", "center": [2, 0.4, 0], "extents": [2, 0.8, 1]}])
        w.write_bev(t, np.zeros((16, 16, 3), np.uint8))
    return path


def test_episode_and_trajectory_round_trip(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode)
    with EpisodeLogReader(p) as r:
        ep = r.episode()
        assert ep.episode_id == "42" and ep.split == "val_unseen" and ep.instruction.text == episode.instruction.text
        assert ep.instruction.tokens == (4, 5, 6)
        np.testing.assert_array_equal(ep.goal_positions, [[3.0, 0.0, -1.0]])
        np.testing.assert_array_equal(ep.gt_locations, episode.gt_locations)
        assert ep.sub_instructions[0].landmarks == ("couch",)
        tr = r.trajectory()
        np.testing.assert_allclose(tr.positions[:, 2], [2.0, 1.75, 1.5, 1.25, 1.0])
        np.testing.assert_allclose(tr.headings, [0.0, 0.1, 0.2, 0.3, 0.4])
        np.testing.assert_allclose(tr.distance_to_goal, [5, 4, 3, 2, 1])
        assert tr.stop_called and tr.num_actions == 4 and tr.episode_id == "42"
        assert [d["cache_key"] for d in r.decisions()] == ["k0", "k1", "k2", "k3", "k4"]
        assert r.stats.images_decoded == 0


def test_trajectory_pass_skips_every_image_chunk(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=20)
    with EpisodeLogReader(p) as r:
        plan = r.chunk_plan(S.TRAJECTORY_TOPICS)
        full = r.chunk_plan([c.topic for c in S.CHANNELS])
        assert plan.image_chunks == 0 and plan.chunks >= 1
        assert full.image_chunks >= 10  # 4 KiB image chunks: one or two frames each
        small = r.chunk_plan([c.topic for c in S.CHANNELS if c.small])
        assert small.image_chunks == 0 and plan.chunks <= small.chunks
        assert small.chunks + full.image_chunks == full.chunks  # images and small messages never share a chunk


def test_observations_round_trip(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode)
    with EpisodeLogReader(p) as r:
        obs = list(r.observations())
    assert len(obs) == 5
    for i, o in enumerate(obs):
        ref = make_observation(i)
        assert o.depth.dtype == np.float32 and o.depth.shape == (24, 32)
        assert np.abs(o.depth - ref.depth).max() <= 0.0005 + 1e-6  # 16UC1: 1 mm quantization
        assert o.depth[0, 0] == 0.0
        np.testing.assert_array_equal(o.rgb, ref.rgb)  # PNG is lossless
        np.testing.assert_allclose(o.T_world_camera, ref.T_world_camera, atol=1e-12)
        assert o.intrinsics == ref.intrinsics and o.timestamp_ns == i * 100_000_000
        assert o.extras["step_index"] == i and o.agent_heading == pytest.approx(0.1 * i)


def test_32fc1_depth_is_exact_and_lz4_reads(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=2, config=LogConfig(compression="lz4", depth_encoding="32FC1"))
    with EpisodeLogReader(p) as r:
        o = list(r.observations(decode_rgb=False))[1]
    np.testing.assert_array_equal(o.depth, make_observation(1).depth)
    assert o.rgb is None


def test_every_json_message_has_its_schema_fields(tmp_path, episode):
    from mcap.reader import make_reader

    p = write_log(tmp_path / "ep.mcap", episode, n=2)
    with open(p, "rb") as f:
        reader = make_reader(f)
        names = set()
        for schema, channel, message in reader.iter_messages():
            assert channel.topic in S.BY_TOPIC and S.BY_TOPIC[channel.topic].schema == schema.name
            names.add(schema.name)
            if channel.message_encoding == "json":
                assert S.missing_required(json.loads(message.data), schema.name) == [], channel.topic
                assert json.loads(schema.data)["title"] == schema.name
            else:
                assert schema.encoding == "protobuf"
    assert {"foxglove.RawImage", "foxglove.CompressedImage", "foxglove.SceneUpdate", "foxglove.CameraCalibration"} <= names


def test_truncated_log_errors_and_recovers_prefix(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=10)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 5])
    with pytest.raises(LogError, match=r"cut\.mcap.*truncated or corrupt.*--recover"):
        EpisodeLogReader(cut)
    with EpisodeLogReader(cut, recover=True) as r:
        assert r.damage and "damaged after" in r.damage
        assert r.episode().episode_id == "42"
        obs = list(r.observations())
    assert 1 <= len(obs) < 10
    for i, o in enumerate(obs):  # the prefix is the first frames, intact
        assert o.timestamp_ns == i * 100_000_000
        assert np.abs(o.depth - make_observation(i).depth).max() <= 0.0005 + 1e-6


def test_missing_channel_lists_topics(tmp_path):
    with EpisodeLogWriter(tmp_path / "e.mcap") as w:
        w.write_step(0, 0, [0, 0, 0], 0.0)
    with EpisodeLogReader(tmp_path / "e.mcap") as r, pytest.raises(LogError, match=r"no messages on /episode \(topics in the log: /agent/path, /agent/step, /tf\)"):
        r.episode()


def test_unexpected_depth_encoding_names_topic_and_time(tmp_path, episode):
    from evaltool.logs.protobuf import encode_raw_image

    with EpisodeLogWriter(tmp_path / "e.mcap") as w:
        w.write_episode(episode)
        w.write_observation(make_observation(0), 0)
        w._write_image(S.DEPTH, 7, encode_raw_image(7, "camera", 2, 2, "rgb8", 6, bytes(12)))
    with EpisodeLogReader(tmp_path / "e.mcap") as r, pytest.raises(LogError, match=r"/camera/depth at t=7 ns: unexpected depth encoding 'rgb8'"):
        list(r.observations())


def test_bad_config_is_refused():
    with pytest.raises(ConfigError, match="compression"):
        LogConfig(compression="gzip")
