"""Landmark memory M_S: back-projection of a rendered box, outliers, matching by label and distance."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from evaltool.data.observation import CameraIntrinsics, Observation, TruthFrame
from evaltool.data.pose import camera_pose_habitat
from evaltool.errors import PerceptionError
from evaltool.perception.memory import Cluster, LandmarkMemory, MemoryConfig
from evaltool.scenes.scene import Scene, SceneObject
from evaltool.sim.render import Renderer

K = CameraIntrinsics.from_hfov(90.0, 256, 256)
CENTRE = np.array([0.0, 0.4, -3.0])
EXTENTS = np.array([1.0, 0.8, 0.6])


def _box_scene() -> Scene:
    box = trimesh.creation.box(extents=EXTENTS)
    box.apply_translation(CENTRE)
    floor = trimesh.creation.box(extents=(20.0, 0.02, 20.0))
    floor.apply_translation((0.0, -0.01, 0.0))
    wall = trimesh.creation.box(extents=(20.0, 3.0, 0.1))
    wall.apply_translation((0.0, 1.5, -6.0))
    meshes = [box, floor, wall]
    verts, faces, ids, off = [], [], [], 0
    for k, m in enumerate(meshes):
        verts.append(m.vertices)
        faces.append(m.faces + off)
        ids.append(np.full(len(m.faces), 7 if k == 0 else -1, dtype=np.int32))
        off += len(m.vertices)
    obj = SceneObject(7, "dresser", CENTRE, EXTENTS)
    return Scene("test/box", np.vstack(verts), np.vstack(faces), np.concatenate(ids), {7: obj}, (0.0,))


def _view(eye, target) -> TruthFrame:
    d = np.asarray(target, float) - np.asarray(eye, float)
    heading = math.atan2(-d[0], -d[2])  # heading 0 faces -Z, left turns positive
    pitch = math.atan2(d[1], math.hypot(d[0], d[2]))
    T = camera_pose_habitat(np.asarray(eye, float), heading, pitch)
    depth, ids, _ = Renderer(_box_scene()).render(K, T, 0.1, 10.0, with_rgb=False)
    return TruthFrame(depth=depth, intrinsics=K, T_world_camera=T, instance_ids=ids)


def test_a_box_back_projects_to_its_true_centre_within_2cm():
    obs = _view((1.6, 1.5, -0.9), CENTRE)  # sees the +x face, the +z face and the top
    mask = obs.instance_ids == 7
    assert mask.sum() > 2000
    c = LandmarkMemory().cluster(mask, obs.depth, K, obs.T_world_camera, 0.1, 10.0)
    assert isinstance(c, Cluster)
    err = float(np.linalg.norm(c.centre - CENTRE))
    assert err < 0.02, err
    assert np.allclose(c.extents, EXTENTS, atol=0.05)
    # a single face seen head-on gives that face's centre: half the depth off, along the view
    front = _view((0.0, 0.4, 0.0), CENTRE)
    f = LandmarkMemory().cluster(front.instance_ids == 7, front.depth, K, front.T_world_camera, 0.1, 10.0)
    assert f.centre[2] == pytest.approx(CENTRE[2] + EXTENTS[2] / 2, abs=0.01)


def test_boundary_bleed_onto_the_background_is_rejected():
    import cv2

    obs = _view((1.6, 1.5, -0.9), CENTRE)
    mask = obs.instance_ids == 7
    bled = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)  # wall and floor pixels join
    assert (bled & (obs.instance_ids != 7)).sum() > 200
    mean_cfg = MemoryConfig(centre="mean", outlier_mad=1e6)  # no rejection, plain mean
    raw = LandmarkMemory(mean_cfg).cluster(bled, obs.depth, K, obs.T_world_camera, 0.1, 10.0)
    kept = LandmarkMemory().cluster(bled, obs.depth, K, obs.T_world_camera, 0.1, 10.0)
    assert kept.inliers < raw.inliers
    assert np.linalg.norm(kept.centre - CENTRE) < 0.1


def test_same_label_instances_3m_apart_stay_two_entries():
    mem = LandmarkMemory(MemoryConfig(match_radius=1.0, reliable_count=2, reliable_spread=0.25))
    a, b = np.array([1.0, 0.5, -2.0]), np.array([4.0, 0.5, -2.0])
    e1 = mem.add("chair", Cluster(a, np.ones(3), 100, 100), 0)
    e2 = mem.add("chair", Cluster(b, np.ones(3), 100, 100), 1)
    e3 = mem.add("chair", Cluster(a + [0.1, 0, 0], np.ones(3), 100, 100), 2)
    e4 = mem.add("table", Cluster(a, np.ones(3), 100, 100), 3)
    assert (e1.id, e2.id, e3.id, e4.id) == (0, 1, 0, 2)
    assert len(mem) == 3
    first = mem.snapshot()[0]
    assert first.count == 2 and first.reliable and np.allclose(first.centre, a + [0.05, 0, 0])
    assert first.spread == pytest.approx(0.05)
    assert not mem.snapshot()[1].reliable  # seen once
    mem.retain(["table"])  # landmark_memory off: only the active query's entries stay
    assert [e.label for e in mem.snapshot()] == ["table"] and len(mem.history()) == 3


def test_bad_masks_are_one_error_or_a_counted_skip():
    obs = _view((1.6, 1.5, -0.9), CENTRE)
    mem = LandmarkMemory()
    with pytest.raises(PerceptionError, match="mask is 224x224 .* depth image is 256x256"):
        mem.cluster(np.ones((224, 224), bool), obs.depth, K, obs.T_world_camera, 0.1, 10.0)
    nodepth = np.zeros_like(obs.depth)
    assert mem.ground("dresser", obs.instance_ids == 7, Observation(nodepth, K, obs.T_world_camera), 0.1, 10.0, 0) is None
    tiny = np.zeros_like(obs.instance_ids, dtype=bool)
    tiny[128, 128:133] = True
    assert mem.ground("dresser", tiny, obs, 0.1, 10.0, 0) is None
    assert dict(mem.skips) == {"no-valid-depth": 1, "too-few-points": 1} and len(mem) == 0
    with pytest.raises(PerceptionError, match="not finite"):
        mem.add_point("dresser", [np.nan, 0, 0], 0)
