"""Segmenters: the oracle's noise model, box, vlm-coarse, mask resampling to depth pixels."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.agent.truth import GroundTruth
from evaltool.data.observation import CameraIntrinsics, Observation, TruthFrame
from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.segmenters import SEGMENTERS, make_segmenter, resample_mask
from evaltool.perception.segmenters.box import box_mask
from evaltool.scenes.scene import SceneObject

K = CameraIntrinsics.from_hfov(90.0, 64, 64)


def _scene():
    """Instance image with a couch (id 1), an armchair (2, its look-alike) and a lamp (3)."""
    ids = np.full((64, 64), -1, np.int32)
    ids[10:30, 5:25] = 1
    ids[10:30, 35:50] = 2
    ids[40:60, 40:60] = 3
    objs = {i: SceneObject(i, c, np.zeros(3), np.ones(3)) for i, c in ((1, "couch"), (2, "armchair"), (3, "lamp"))}
    depth = np.full((64, 64), 2.0, np.float32)
    frame = TruthFrame(depth, K, np.eye(4), instance_ids=ids)  # the handle serves it as the current frame
    return frame, GroundTruth(objs, (), None, "e1", frames=lambda object_ids=None, pad=0: frame)


def _oracle(**cfg):
    s = make_segmenter("oracle", {"boundary_rate": 0.0, "miss_rate": 0.0, "confusion_rate": 0.0,
                                  "false_positive_rate": 0.0, **cfg})
    obs, truth = _scene()
    s.reset("e1", truth)
    return s, obs


def test_noiseless_oracle_returns_the_asked_instances_exactly():
    s, obs = _oracle()
    (seg,) = s.segment(obs.public(), ("couch",))  # the frame it is given has no instance image: the handle's
    assert seg.label == "couch" and np.array_equal(seg.mask, obs.instance_ids == 1)
    assert s.segment(obs, ("bed",)) == []  # a category the scene lacks: nothing, no error
    assert s.privileged and "oracle" in s.stand_ins[0]


def test_oracle_noise_model():
    s, obs = _oracle(confusion_rate=1.0)
    assert sorted(int(np.unique(obs.instance_ids[g.mask])[0]) for g in s.segment(obs, ("couch",))) == [1, 2]
    s, obs = _oracle(miss_rate=1.0)
    assert s.segment(obs, ("couch", "lamp")) == []
    s, obs = _oracle(false_positive_rate=1.0)
    segs = s.segment(obs, ("couch",))
    assert len(segs) == 2 and int(np.unique(obs.instance_ids[segs[1].mask])[0]) == 3  # lamp, not the look-alike
    s, obs = _oracle(boundary_rate=1.0, boundary_px=2)
    sizes = {s.segment(obs, ("lamp",))[0].pixels for _ in range(20)}
    assert sizes == {16 * 16, 24 * 24 - 8}  # eroded or dilated by 2 px (the elliptic kernel rounds 4 corners)
    a, _ = _oracle(boundary_rate=0.5, miss_rate=0.3)
    b, _ = _oracle(boundary_rate=0.5, miss_rate=0.3)
    runs = [[[g.pixels for g in x.segment(obs, ("couch", "lamp"))] for _ in range(5)] for x in (a, b)]
    assert runs[0] == runs[1]  # same seed and episode: the same noise


def test_oracle_without_truth_or_instance_image_is_one_clear_error():
    s = make_segmenter("oracle")
    obs, _ = _scene()
    s.reset("e1", None)
    with pytest.raises(PerceptionError, match="needs the simulator's ground truth"):
        s.segment(obs.public(), ("couch",))
    blind = GroundTruth({}, (), None, "e1", frames=lambda object_ids=None, pad=0: TruthFrame.of(obs.public(), None))
    s.reset("e1", blind)
    with pytest.raises(PerceptionError, match="needs the frame's instance image"):
        s.segment(obs.public(), ("couch",))
    s.reset("e1", GroundTruth({}, (), None, "e1"))
    with pytest.raises(PerceptionError, match="ground truth has no frames"):
        s.segment(obs.public(), ("couch",))
    with pytest.raises(ConfigError, match="miss_rate = 2"):
        make_segmenter("oracle", {"miss_rate": 2})


def test_box_and_vlm_coarse():
    m = np.zeros((8, 8), bool)
    m[2, 3] = m[5, 6] = True
    assert box_mask(m).sum() == 4 * 4 and box_mask(np.zeros((3, 3), bool)).sum() == 0
    obs, truth = _scene()
    b = make_segmenter("box", {"base_config": {"miss_rate": 0.0, "boundary_rate": 0.0, "confusion_rate": 0.0}})
    b.reset("e1", truth)
    assert b.privileged and b.segment(obs, ("lamp",))[0].pixels == 400
    c = make_segmenter("vlm-coarse", {"bearing_error_deg": 0.0, "range_error": 0.0,
                                      "base_config": {"miss_rate": 0.0, "boundary_rate": 0.0, "confusion_rate": 0.0}})
    c.reset("e1", truth)
    (seg,) = c.segment(obs, ("lamp",))
    u, v = 50.0, 50.0  # median pixel centre of rows/cols 40..59
    expect = np.array([(u - K.cx) / K.fx * 2.0, (v - K.cy) / K.fy * 2.0, 2.0])
    assert seg.mask is None and np.allclose(seg.position, expect, atol=1e-6)
    with pytest.raises(ConfigError, match="expected a mask segmenter"):
        make_segmenter("box", {"base": "box"})
    assert set(SEGMENTERS.names()) == {"oracle", "box", "vlm-coarse", "sam3"}


def test_masks_are_resampled_from_rgb_to_depth_pixels():
    rgb, depth = CameraIntrinsics.from_hfov(90.0, 224, 224), CameraIntrinsics.from_hfov(90.0, 256, 256)
    m = np.zeros((224, 224), bool)
    m[56:168, 56:168] = True  # the central half of the view
    out = resample_mask(m, rgb, depth)
    assert out.shape == (256, 256)
    rows = np.flatnonzero(out.any(axis=1))
    assert (rows[0], rows[-1]) == (64, 191) and out.sum() == 128 * 128
    assert np.array_equal(resample_mask(m, rgb, rgb), m)
    with pytest.raises(PerceptionError, match="mask is 256x256 .* its camera is 224x224"):
        resample_mask(out, rgb, depth)


@pytest.mark.parametrize("fp", [0.0, 1.0])
def test_oracle_asks_for_the_pixels_it_reads_and_the_whole_frame_only_for_a_false_positive(fp):
    """segment_frames first asks for the asked labels' and look-alikes' objects (with the boundary
    as padding); only a drawn false positive, whose pool is every visible object, needs the whole
    frame. The segments are those of segment() on the whole frame, draw for draw."""
    from dataclasses import replace

    cfg = {"boundary_rate": 1.0, "boundary_px": 2, "confusion_rate": 1.0, "false_positive_rate": fp}
    whole_seg, obs = _oracle(**cfg)
    want = whole_seg.segment(obs, ("couch",))
    s, _ = _oracle(**cfg)
    asked = []

    def frames(object_ids=None, pad=0):
        asked.append(None if object_ids is None else (sorted(int(i) for i in object_ids), pad))
        if object_ids is None:
            return obs
        keep = np.isin(obs.instance_ids, list(object_ids))
        return replace(obs, instance_ids=np.where(keep, obs.instance_ids, -1), extras={"partial": True})

    got, used = s.segment_frames(frames, ("couch",))
    assert asked[0] == ([1, 2], 2)  # the couch and its look-alike armchair, padded by boundary_px
    assert asked[1:] == ([None] if fp else [])
    assert type(used) is Observation and (used.depth is obs.depth if fp else used.extras["partial"])
    assert [(g.label, g.score) for g in got] == [(w.label, w.score) for w in want]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g.mask, w.mask)
    assert len(got) == (3 if fp else 2)  # couch, armchair as couch, and the lamp as a false positive
