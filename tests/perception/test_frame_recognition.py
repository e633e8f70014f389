"""The frame-recognition stand-in: what it sees of the frames of E_t (bearing, apparent size, noise
rates over many seeded draws), what it never gives (a metric position), and that E_t bounds it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from evaltool.agent.truth import GroundTruth
from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import camera_pose_habitat
from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.frame_recognition import FrameRecognitionConfig, FrameRecognizer, Sighting
from evaltool.scenes.scene import SceneObject

W = H = 64
INTR = CameraIntrinsics.from_hfov(90.0, W, H)  # fx = 32: a pixel column u is atan((cx - u) / 32) to the left
OBJECTS = {1: "couch", 2: "armchair", 3: "lamp", 4: "bed"}
NOISELESS = FrameRecognitionConfig(miss_rate=0.0, confusion_rate=0.0, stride=1, min_pixels=1)


def truth(instances=None, episode="ep"):
    """The handle of the test scene; ``instances`` its instance-image source (``instances_at``)."""
    objs = {i: SceneObject(i, cat, np.array([float(i), 0.5, -3.0]), np.ones(3)) for i, cat in OBJECTS.items()}
    return GroundTruth(objs, (), None, episode, instances_at=instances)


def frame(step: int, heading: float = 0.0, depth: float = 2.0) -> Observation:
    T = camera_pose_habitat(np.array([0.0, 1.25, 0.0]), heading)
    return Observation(np.full((H, W), depth, np.float32), INTR, T, timestamp_ns=step, agent_heading=heading,
                       extras={"step": step})


def blocks(*items):
    """An instance image source: the same image at every pose, ``(id, rows, cols)`` blocks on it."""
    img = np.full((H, W), -1, np.int32)
    for oid, rows, cols in items:
        img[rows, cols] = oid

    def instances(f, stride):
        return img[::stride, ::stride]

    return instances


def recognizer(instances, config=NOISELESS, episode="ep"):
    return FrameRecognizer(config, truth(instances, episode), episode)


@pytest.mark.parametrize("cols,sign", [(slice(4, 12), 1.0), (slice(52, 60), -1.0)])
def test_bearing_is_positive_to_the_left_and_follows_the_pixel_column(cols, sign):
    (s,) = recognizer(blocks((1, slice(28, 36), cols))).sightings([frame(0)], 0.0, ("couch",))
    u = (cols.start + cols.stop) / 2.0  # the block's centroid column, in pixel-centre coordinates
    assert math.copysign(1.0, s.bearing) == sign
    assert s.bearing == pytest.approx(math.atan((INTR.cx - u) / INTR.fx), abs=1e-9)
    (mid,) = recognizer(blocks((1, slice(28, 36), slice(28, 36)))).sightings([frame(0)], 0.0, ("couch",))
    assert abs(mid.bearing) < 1e-9


def test_a_frame_before_a_turn_gives_the_bearing_from_the_heading_now():
    rec = recognizer(blocks((1, slice(28, 36), slice(28, 36))))  # dead ahead when the frame was taken
    (now,) = rec.sightings([frame(0, heading=0.0)], math.radians(30.0), ("couch",))  # then the agent turned left
    assert now.bearing == pytest.approx(math.radians(-30.0), abs=1e-9)  # so it lies 30 deg to the right now


def test_apparent_size_is_the_share_of_the_image_at_any_stride():
    items = ((4, slice(0, 16), slice(0, 32)), (3, slice(40, 44), slice(40, 44)))
    for stride in (1, 2, 4):
        cfg = dataclasses.replace(NOISELESS, stride=stride)
        seen = recognizer(blocks(*items), cfg).sightings([frame(0)], 0.0, ("bed", "lamp"))
        assert {x.label: x.size for x in seen} == {"bed": pytest.approx(16 * 32 / (W * H)), "lamp": pytest.approx(16 / (W * H))}
    near, far = (recognizer(blocks((1, r, r))).sightings([frame(0)], 0.0, ("couch",))[0]
                 for r in (slice(16, 48), slice(28, 36)))
    assert near.size == pytest.approx(16 * far.size)


def test_min_pixels_counts_full_resolution_pixels():
    cfg = dataclasses.replace(NOISELESS, min_pixels=17, stride=2)
    small = blocks((3, slice(40, 44), slice(40, 44)))  # 16 px at full resolution
    assert recognizer(small, cfg).sightings([frame(0)], 0.0, ("lamp",)) == ()
    assert len(recognizer(small, dataclasses.replace(cfg, min_pixels=16)).sightings([frame(0)], 0.0, ("lamp",))) == 1


def test_only_the_asked_labels_and_only_objects_of_them():
    rec = recognizer(blocks((1, slice(0, 8), slice(0, 8)), (3, slice(20, 30), slice(20, 30))))
    assert [x.label for x in rec.sightings([frame(0)], 0.0, ("lamp",))] == ["lamp"]
    assert rec.sightings([frame(0)], 0.0, ("toilet",)) == ()
    assert rec.sightings([frame(0)], 0.0, ()) == ()


def test_no_metric_position_leaks():
    assert {f.name for f in dataclasses.fields(Sighting)} == {"label", "bearing", "size", "age"}
    rec = recognizer(blocks((1, slice(20, 30), slice(10, 20))))
    (s,) = rec.sightings([frame(0)], 0.0, ("couch",))
    assert all(isinstance(v, (str, float, int)) for v in dataclasses.astuple(s))  # scalars: no point, no id
    # no depth is read: the same pixels at 1 m or at 9 m (or with no valid depth) give the same sighting
    for depth in (1.0, 9.0, 0.0, np.nan):
        assert recognizer(blocks((1, slice(20, 30), slice(10, 20)))).sightings([frame(0, depth=depth)], 0.0, ("couch",)) == (s,)


def test_e_t_bounds_it_newest_first_and_nothing_kept_after():
    couch = blocks((1, slice(20, 30), slice(10, 20)))
    rec = recognizer(couch)
    frames = [frame(0), frame(1), frame(2)]
    seen = rec.sightings(frames, 0.0, ("couch",))
    assert [x.age for x in seen] == [0, 1, 2]
    assert rec.sightings(frames[-1:], 0.0, ("couch",)) == seen[:1]  # E_t of one frame: only its sighting
    assert len(rec._frames) == 1  # the instance images of frames that left E_t are dropped
    assert rec.sightings((), 0.0, ("couch",)) == () and rec._frames == {}


def test_e_t_frames_are_the_only_source():
    """The loop hands the recognizer E_t as the frame buffer holds it: with frame_memory 0 it holds none."""
    from evaltool.agent.state import FrameBuffer

    couch = blocks((1, slice(20, 30), slice(10, 20)))
    for k in (0, 1, 3):
        buf = FrameBuffer(k)
        for step in range(5):
            buf.push(frame(step))
        seen = recognizer(couch).sightings(buf.frames(), 0.0, ("couch",))
        assert len(seen) == k and [x.age for x in seen] == list(range(k))


def test_miss_and_confusion_rates_over_many_seeded_draws():
    cfg = FrameRecognitionConfig(miss_rate=0.2, confusion_rate=0.3, stride=1, min_pixels=1)
    img = blocks((1, slice(0, 10), slice(0, 10)), (2, slice(30, 40), slice(30, 40)))  # a couch and an armchair
    hits = {"couch": 0, "armchair": 0}
    n = 0
    for ep in range(40):
        rec = recognizer(img, cfg, episode=f"ep{ep}")
        frames = [frame(step) for step in range(50)]
        for f in frames:
            for x in rec.sightings([f], 0.0, ("couch",)):
                hits["couch" if x.bearing > 0 else "armchair"] += 1  # the couch is left, the armchair right
            n += 1
    assert hits["couch"] / n == pytest.approx(0.8, abs=0.03)  # miss 0.2
    assert hits["armchair"] / n == pytest.approx(0.3, abs=0.03)  # the look-alike, taken for a couch


def test_the_same_frame_is_seen_the_same_at_every_decision_and_the_seed_matters():
    cfg = FrameRecognitionConfig(miss_rate=0.5, confusion_rate=0.5, stride=1, min_pixels=1)
    img = blocks((1, slice(0, 10), slice(0, 10)), (2, slice(30, 40), slice(30, 40)))
    frames = [frame(s) for s in range(30)]

    def draws(c):
        rec = recognizer(img, c)
        return [len(rec.sightings([f], 0.0, ("couch",))) for f in frames]

    assert draws(cfg) == draws(cfg)
    assert draws(cfg) != draws(dataclasses.replace(cfg, seed=1))


@pytest.mark.parametrize("field,value", [("miss_rate", 1.5), ("confusion_rate", -0.1), ("min_pixels", 0), ("stride", 0)])
def test_bad_settings_are_config_errors(field, value):
    with pytest.raises(ConfigError, match=field):
        FrameRecognitionConfig(**{field: value})


def test_it_needs_the_ground_truth():
    with pytest.raises(PerceptionError, match="ground truth"):
        FrameRecognizer(NOISELESS, None)
