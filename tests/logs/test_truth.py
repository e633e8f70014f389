"""Per-frame visibility truth: instance-image counts, the benchmark's active sub-instruction, the
/truth/* channels of a recorded run, and the sidecar of robot logs."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from evaltool.data.episode import LandmarkAnnotation, SubInstruction
from evaltool.errors import DataError
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.truth import ReferenceProgress, load_sidecar

from .conftest import make_episode


def test_reference_progress_walks_the_sub_instructions_in_order():
    path = np.array([[0.0, 0.0, -0.25 * i] for i in range(21)])  # 5 m straight, 21 gt points
    ep = replace(
        make_episode(), gt_locations=path,
        sub_instructions=(SubInstruction("pass the couch", ("couch",), ("3",)), SubInstruction("go to the lamp", ("lamp",), ("5",)),
                          SubInstruction("stop at the door", ("door",), ("9",))),
        landmarks=(LandmarkAnnotation("3", "couch", np.array([0.5, 0.0, -1.0])),  # beside point 4
                   LandmarkAnnotation("5", "lamp", np.array([-0.4, 0.0, -3.0]))),  # beside point 12
    )
    rp = ReferenceProgress(ep)
    assert rp.bounds.tolist() == [4, 12, 20]
    got = [rp.update([0.0, 0.0, z])[0] for z in (0.0, -0.9, -1.3, -2.9, -3.4, -1.0, -4.9)]
    assert got == [0, 0, 1, 1, 2, 2, 2]  # walking back does not undo progress
    assert rp.progress == 20


def test_recorded_run_logs_truth_per_frame(recorded_run):
    from evaltool.scenes.resolve import open_scene
    from evaltool.sim.presets import get_preset
    from evaltool.sim.render import Renderer
    from tests.runs.bench import load_tiny

    run, (_, root, build) = recorded_run
    with EpisodeLogReader(run / "episodes" / "1.mcap") as r:
        ep = r.episode()
        track = r.visibility_truth()
        frames = sum(1 for _ in r.observations(decode_rgb=False))
        topics = r.topics()
    assert topics["/truth/visibility"][1] == frames == len(track.frames)
    goal_obj = ep.info["goal_object_id"]
    last = track.frames[max(track.frames)]
    assert goal_obj in last.keys  # the oracle stops in view of the goal object
    assert track.frames[0].active_index == 0 and last.active_index >= 1  # progress along the reference path
    assert last.relevant == ep.sub_instructions[last.active_index].landmark_ids
    seen = {k for f in track.frames.values() for k in f.keys}
    assert seen == set(track.objects)  # every object seen has its centre and category logged once
    for f in track.frames.values():
        assert sum(f.pixels) <= 256 * 256 and all(p > 0 for p in f.pixels)
        assert all(track.objects[k]["category"] == lab for k, lab in zip(f.keys, f.labels, strict=True))
    # the counts are those of the instance image rendered at the logged camera pose
    ep1 = next(e for e in load_tiny(build) if e.episode_id == "1")
    step = max(track.frames, key=lambda k: len(track.frames[k].keys))
    with EpisodeLogReader(run / "episodes" / "1.mcap") as r:
        obs = next(o for o in r.observations(decode_rgb=False) if o.extras["step_index"] == step)
    p = get_preset("r2r")
    _, ids, _ = Renderer(open_scene(ep1.scene_id, root / "test-tiny" / "scenes")).render(
        p.depth_intrinsics, obs.T_world_camera, p.min_depth, p.max_depth, with_rgb=False)
    u, c = np.unique(ids[ids >= 0], return_counts=True)
    f = track.frames[step]
    assert len(f.keys) >= 3 and set(f.keys) == {str(i) for i in u}
    np.testing.assert_allclose(f.pixels, [int(c[list(u).index(int(k))]) for k in f.keys], rtol=0.01, atol=3)


def test_sidecar_truth_and_its_bad_input(tmp_path):
    p = tmp_path / "robot.truth.json"
    p.write_text(json.dumps({"version": 1, "frames": [{"step_index": 0, "visible": ["chair", {"label": "table", "pixels": 900}],
                                                        "relevant": ["chair"]}, {"t_ns": 5, "visible": []}]}))
    track = load_sidecar(p, steps={5: 1})
    assert track.frames[0].visible(1000) == {"chair": "chair"} and track.frames[0].relevant == ("chair",)
    assert track.frames[1].keys == () and track.at(7) is track.frames[1]
    for doc, msg in (({"frames": [{"visible": ["x"]}]}, "integer step_index"),
                     ({"frames": [{"step_index": 0, "visible": [3]}]}, "expected a label"),
                     ({"frames": [{"step_index": 0, "seen": []}]}, "unknown key 'seen'"),
                     ({"frames": [{"step_index": 0}, {"step_index": 0}]}, "given twice"),
                     ({"frame": []}, "'frames' list")):
        p.write_text(json.dumps(doc))
        with pytest.raises(DataError, match=msg):
            load_sidecar(p)
    p.write_text("{not json")
    with pytest.raises(DataError, match="invalid JSON at line 1"):
        load_sidecar(p)


@pytest.mark.slow
def test_record_truth_settings_are_validated_and_can_be_turned_off(tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.runs.config import load_run_config
    from tests.replay_fixtures import record_run

    for bad in ({"truth": "yes"}, {"truth_instances": 1}):
        with pytest.raises(ConfigError, match="expected bool"):
            load_run_config(None, {"record": bad})
    run, _ = record_run(tmp_path, limit=1, truth_instances=False)
    with EpisodeLogReader(run / "episodes" / "1.mcap") as r:
        topics = r.topics()
        assert "/truth/visibility" in topics and "/truth/instances" not in topics
        assert all(o.instance_ids is None for o in r.observations(decode_rgb=False, instances=True))
        assert not any(hasattr(o, "instance_ids") for o in r.observations(decode_rgb=False))  # not asked: none
