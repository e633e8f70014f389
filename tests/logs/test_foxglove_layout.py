"""docs/foxglove-layout.json names only topics, fields and frames that the episode-log writer produces."""

import json
from pathlib import Path

import pytest

from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader

from .test_log_roundtrip import write_log

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
FRAMES = {S.ROS_MAP_FRAME, S.WORLD_FRAME, S.BASE_FRAME, S.CAMERA_FRAME}


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text())


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def _strings(node):
    if isinstance(node, dict):
        for k, v in node.items():
            yield k
            yield from _strings(v)
    elif isinstance(node, list):
        for v in node:
            yield from _strings(v)
    elif isinstance(node, str):
        yield node


def _named_paths(layout) -> dict[str, str]:
    """message path -> panel id, for every topic or topic.field the panels name."""
    out = {}
    for pid, cfg in layout["configById"].items():
        mode = cfg.get("imageMode", {})
        for key in ("imageTopic", "calibrationTopic"):
            if mode.get(key):
                out[mode[key]] = pid
        if cfg.get("topicPath"):
            out[cfg["topicPath"]] = pid
        for topic in cfg.get("topics", {}):
            out[topic] = pid
        for p in cfg.get("paths", []):
            out[p["value"]] = pid
    return out


def _split(path: str) -> tuple[str, list[str]]:
    topic = max((t for t in S.BY_TOPIC if path == t or path.startswith(t + ".")), key=len, default=None)
    assert topic is not None, f"{path}: not a topic of evaltool.logs.schemas"
    rest = path[len(topic) + 1 :]
    return topic, rest.split(".") if rest else []


def _field_schema(schema_name: str, fields: list[str]) -> dict:
    node = S.JSON_SCHEMAS[schema_name]
    for f in fields:
        assert f in node.get("properties", {}), f"{schema_name} has no field {f!r}"
        node = node["properties"][f]
    return node


def test_panels_and_tree_agree(layout):
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(set(leaves)) == len(leaves)
    kinds = {pid.split("!")[0] for pid in leaves}
    assert {"3D", "Image", "Table", "Plot"} <= kinds


def test_every_topic_and_field_is_one_the_writer_produces(layout, tmp_path, episode):
    named = _named_paths(layout)
    # nothing that looks like a topic escapes the extraction above
    assert {s for s in _strings(layout) if s.startswith("/")} == set(named)
    p = write_log(tmp_path / "ep.mcap", episode, n=3)
    with EpisodeLogReader(p) as r:
        logged = r.topics()
    for path, pid in named.items():
        topic, fields = _split(path)
        assert logged.get(topic, ("", 0))[1] > 0, f"{pid}: {topic} is not in a written log"
        ch = S.BY_TOPIC[topic]
        if fields:
            assert ch.encoding == "json", f"{pid}: {path} names a field of a protobuf image"
            _field_schema(ch.schema, fields)
        kind = pid.split("!")[0]
        if kind == "Plot":
            assert _field_schema(ch.schema, fields)["type"] in ("boolean", "number", "integer"), path
    images = {layout["configById"][pid]["imageMode"]["imageTopic"] for pid in named.values() if pid.startswith("Image!")}
    assert images == {S.RGB.topic, S.DEPTH.topic, S.BEV.topic}
    assert named[S.PATH.topic].startswith("3D!") and named[S.LANDMARKS.topic].startswith("3D!")
    assert named[S.DECISION.topic].startswith("Table!") and named[f"{S.TRIGGER.topic}.fired"].startswith("Plot!")


def test_frames_named_are_in_the_tf_tree(layout, tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=2)
    with EpisodeLogReader(p) as r:
        tf = {f for _, m in r.messages(S.TF.topic) for f in (m["parent_frame_id"], m["child_frame_id"])}
    assert tf == FRAMES
    three_d = layout["configById"]["3D!episode"]
    named = {k.removeprefix("frame:") for k in three_d["transforms"]} | {three_d["followTf"]}
    named |= {layer["frameId"] for layer in three_d["layers"].values()}
    assert named <= tf


def test_path_channel_holds_every_step_so_far(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=4)
    with EpisodeLogReader(p) as r:
        steps = r.steps()
        paths = [json.loads(d) for _, _, d in r.iter_raw([S.PATH.topic])]
        assert r.chunk_plan(S.TRAJECTORY_TOPICS).image_chunks == 0  # scoring never reads it
    assert [len(m["poses"]) for m in paths] == [1, 2, 3, 4]
    assert paths[-1]["frame_id"] == S.WORLD_FRAME and S.missing_required(paths[-1], "foxglove.PosesInFrame") == []
    for pose, step in zip(paths[-1]["poses"], steps, strict=True):
        assert [pose["position"][k] for k in "xyz"] == pytest.approx(step["position"])
