"""Object boxes and pixel windows: a window holds every pixel that shows one of its objects."""

import numpy as np
import pytest

from evaltool.data.pose import camera_pose_habitat
from evaltool.scenes.generator import generate_scene
from evaltool.sim.footprint import ObjectBoxes, pixel_window
from evaltool.sim.navigable import compute_navigable_map
from evaltool.sim.presets import get_preset
from evaltool.sim.render import Renderer
from tests.sim.factories import box, scene_from_parts


@pytest.fixture(scope="module")
def scene():
    return generate_scene(2)


def test_boxes_hold_each_object_s_vertices(scene):
    boxes = ObjectBoxes.of(scene)
    assert set(boxes.ids.tolist()) == set(np.unique(scene.face_object_ids[scene.face_object_ids >= 0]).tolist())
    for k, oid in enumerate(boxes.ids):
        v = scene.vertices[np.unique(scene.faces[scene.face_object_ids == oid])].astype(np.float32)
        np.testing.assert_array_equal(boxes.lo[k], v.min(axis=0))
        np.testing.assert_array_equal(boxes.hi[k], v.max(axis=0))
    lo, hi = boxes.select([int(boxes.ids[1]), 10**6, int(boxes.ids[0])])  # an unknown id never shows
    np.testing.assert_array_equal(lo, boxes.lo[:2])
    np.testing.assert_array_equal(hi, boxes.hi[:2])


@pytest.mark.parametrize("preset", ["r2r", "rxr"])
def test_every_pixel_of_an_object_lies_in_its_window(scene, preset):
    p = get_preset(preset)
    nav = compute_navigable_map(scene, agent_radius=p.agent_radius, agent_height=p.agent_height)
    renderer, boxes = Renderer(scene), ObjectBoxes.of(scene)
    cells = np.argwhere(nav.grid)
    rng = np.random.default_rng(3)
    intr, share = p.depth_intrinsics, []
    for cell in cells[rng.choice(len(cells), 12, replace=False)]:
        pos = nav.cell_centers(cell[None])[0]
        for heading, pitch in ((rng.uniform(-np.pi, np.pi), 0.0), (rng.uniform(-np.pi, np.pi), -0.5)):
            T = camera_pose_habitat(pos + [0.0, p.camera_height, 0.0], heading, pitch)
            _, ids, _ = renderer.render(intr, T, with_rgb=False)
            for k, oid in enumerate(boxes.ids):
                win = pixel_window(boxes.lo[k : k + 1], boxes.hi[k : k + 1], intr, T)
                shown = ids == oid
                assert not (shown & ~win).any(), f"object {oid}: {int((shown & ~win).sum())} pixels outside its window"
                if shown.any():
                    share.append(win.mean())
    assert share and np.median(share) < 0.5  # the windows are much smaller than the frame


def test_windows_of_boxes_behind_around_and_ahead():
    from evaltool.data.observation import CameraIntrinsics

    intr = CameraIntrinsics.from_hfov(90, 64, 48)
    T = np.eye(4)  # at the origin, looking along +z (OpenCV camera frame = world frame)
    behind = pixel_window(np.array([[-1.0, -1.0, -3.0]]), np.array([[1.0, 1.0, -2.0]]), intr, T)
    around = pixel_window(np.array([[-1.0, -1.0, -1.0]]), np.array([[1.0, 1.0, 1.0]]), intr, T)
    ahead = pixel_window(np.array([[-0.1, -0.1, 2.0]]), np.array([[0.1, 0.1, 2.5]]), intr, T)
    assert not behind.any() and around.all()
    v, u = np.nonzero(ahead)
    # x/z in [-0.05, 0.05]: u + 0.5 - 32 in [-1.6, 1.6] -> u in 30..33, and the margin of 2 pixels
    assert (u.min(), u.max(), v.min(), v.max()) == (28, 35, 20, 27)
    assert not pixel_window(np.zeros((0, 3)), np.zeros((0, 3)), intr, T).any()
    padded = pixel_window(np.array([[-0.1, -0.1, 2.0]]), np.array([[0.1, 0.1, 2.5]]), intr, T, pad=3)
    v, u = np.nonzero(padded)
    assert (u.min(), u.max(), v.min(), v.max()) == (25, 38, 17, 30)
    with pytest.raises(ValueError, match="pad"):
        pixel_window(np.zeros((0, 3)), np.zeros((0, 3)), intr, T, pad=-1)


def test_render_pixels_equals_the_whole_frame_there():
    parts = [(box([0.0, 0.5, -3.0], [1.0, 1.0, 1.0]), 1, "table"), (box([1.5, 0.4, -2.0], [0.5, 0.8, 0.5]), 2, "bed"),
             (box([0.0, -0.05, 0.0], [10.0, 0.1, 10.0]), -1, "floor")]
    scene = scene_from_parts(parts)
    r = Renderer(scene)
    p = get_preset("rxr")
    T = camera_pose_habitat(np.array([0.1, 1.25, 0.3]), 0.2, -0.3)
    depth, ids, _ = r.render(p.depth_intrinsics, T, 0.5, 5.0, with_rgb=False)
    pix = np.random.default_rng(1).choice(depth.size, 5000, replace=False)
    d, i = r.render_pixels(p.depth_intrinsics, T, pix, 0.5, 5.0)
    np.testing.assert_array_equal(d, depth.ravel()[pix])
    np.testing.assert_array_equal(i, ids.ravel()[pix])
    win = r.window(p.depth_intrinsics, T, [1])
    assert win.any() and not win.all() and not ((ids == 1) & ~win).any()
