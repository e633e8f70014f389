"""Episode logs keep their own schema: every message of a recorded run and of an imported robot log
validates against the JSON Schema (or decodes with the protobuf schema) the log ships, and ``/agent/path``
stays bounded so a log grows linearly with its length."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from evaltool.logs import schemas as S
from evaltool.logs.importer import import_log
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.writer import PATH_POSES, EpisodeLogWriter
from tests.logs.conftest import make_episode


def _validate_every_message(path: Path, every: int = 1) -> dict[str, int]:
    """Per topic, how many messages it has; every message of each topic is checked, or with ``every`` > 1
    the first 50 and every ``every``-th one after (jsonschema takes ~1 ms for a 257-pose path); fails on
    the first that does not validate."""
    counts: dict[str, int] = {}
    decoders = DecoderFactory()
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        validators: dict[int, jsonschema.protocols.Validator] = {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None, channel.topic
            assert S.BY_TOPIC[channel.topic].schema == schema.name
            seen = counts.get(channel.topic, 0)
            counts[channel.topic] = seen + 1
            if seen >= 50 and seen % every:
                continue
            if schema.encoding == "jsonschema":
                if schema.id not in validators:
                    doc = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(doc)
                    assert schema.data == S.schema_bytes(S.BY_TOPIC[channel.topic])  # the shipped schema
                    validators[schema.id] = jsonschema.Draft202012Validator(doc)
                errors = sorted(validators[schema.id].iter_errors(json.loads(message.data)), key=str)
                assert not errors, f"{channel.topic} at {message.log_time}: {errors[0].message}"
            else:
                assert schema.encoding == "protobuf"
                decoders.decoder_for(channel.message_encoding, schema)(message.data)  # raises if it does not parse
    return counts


def test_every_topic_of_a_recorded_run_validates(recorded_run):
    run, _ = recorded_run
    logs = sorted((run / "episodes").glob("*.mcap"))
    assert logs
    for log in logs:
        counts = _validate_every_message(log)
        assert {"/episode", "/agent/step", "/agent/decision", "/camera/depth", "/agent/path"} <= set(counts), sorted(counts)
        with EpisodeLogReader(log) as reader:
            assert isinstance(reader.episode().episode_id, str)


def test_every_topic_of_an_imported_robot_log_validates(shared_data, tmp_path):
    out = tmp_path / "nav2.mcap"
    import_log(shared_data / "logs" / "nav2_turtlebot.mcap", "nav2", "go to the kitchen", out, episode_id="42")
    counts = _validate_every_message(out, every=20)
    assert counts["/agent/step"] == 2639 and counts["/agent/path"] == 2639


def _pose_only_log(path: Path, steps: int) -> Path:
    """A pose-only log of ``steps`` steps along a square spiral, as an import writes one."""
    with EpisodeLogWriter(path) as w:
        w.write_episode(make_episode("7"))
        for i in range(steps):
            a = 0.01 * i
            w.write_step(i * 33_000_000, i, [a * math.cos(a), 0.0, a * math.sin(a)], a)
    return path


def _path_messages(path: Path) -> list[dict]:
    with open(path, "rb") as fh:
        return [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/agent/path"])]


def test_the_path_message_is_bounded_and_keeps_the_whole_path(tmp_path):
    log = _pose_only_log(tmp_path / "a.mcap", 2000)
    messages = _path_messages(log)
    assert len(messages) == 2000
    sizes = [len(m["poses"]) for m in messages]
    assert max(sizes) <= PATH_POSES + 1 and sizes[:5] == [1, 2, 3, 4, 5]
    with EpisodeLogReader(log) as reader:
        positions = reader.trajectory().positions
    for k in (10, 700, 1999):  # each message starts at the start and ends at the current pose
        poses = np.array([[p["position"][c] for c in "xyz"] for p in messages[k]["poses"]])
        np.testing.assert_allclose(poses[0], positions[0])
        np.testing.assert_allclose(poses[-1], positions[k])
        # the kept poses are the path's own, in order, evenly spaced in steps
        stride = 1 << max(0, math.ceil(math.log2((k + 1) / (PATH_POSES + 1))))
        kept = positions[: k + 1 : stride]
        np.testing.assert_allclose(poses[: len(kept)], kept)


@pytest.mark.slow
def test_a_ten_times_longer_log_is_about_ten_times_the_size(tmp_path):
    short = _pose_only_log(tmp_path / "short.mcap", 2_500).stat().st_size
    long = _pose_only_log(tmp_path / "long.mcap", 25_000).stat().st_size
    assert 7.0 < long / short < 13.0, (short, long)
