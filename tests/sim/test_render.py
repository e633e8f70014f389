import math

import numpy as np
import pytest

from evaltool.data.observation import CameraIntrinsics
from evaltool.data.pose import camera_pose_habitat
from evaltool.errors import ConfigError
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.render import AMBIENT, DepthNoise, Renderer
from tests.sim.factories import box, room_parts, scene_from_parts

INTR = CameraIntrinsics.from_hfov(90.0, 64, 48)


@pytest.fixture(scope="module")
def big_room():
    # walls at x = +-10, z = +-10 (inner faces), floor y = 0, ceiling y = 10
    return Renderer(scene_from_parts(room_parts(size_x=20.0, size_z=20.0, height=10.0)))


def test_depth_facing_wall_is_planar_3m(big_room):
    T = camera_pose_habitat([0.0, 5.0, -7.0], heading=0.0)  # faces -Z, wall at z = -10
    depth, ids, _ = big_room.render(INTR, T, 0.0, 10.0)
    assert depth.dtype == np.float32 and depth.shape == (48, 64)
    np.testing.assert_allclose(depth, 3.0, atol=1e-4)
    assert (ids == NO_OBJECT).all()


def test_off_axis_wall_gives_planar_not_range_depth():
    tall = Renderer(scene_from_parts(room_parts(size_x=20.0, size_z=20.0, height=40.0)))
    heading = math.radians(30.0)
    c = np.array([1.0, 20.0, -7.0])
    T = camera_pose_habitat(c, heading=heading)
    depth, _, _ = tall.render(INTR, T, 0.0, 20.0)
    u, v = np.meshgrid(np.arange(64) + 0.5, np.arange(48) + 0.5)
    d_cam = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones_like(u)], axis=-1)
    d_world = d_cam @ T[:3, :3].T
    # all rays hit the wall z = -10 for this pose (field of view 90 deg, yaw 30 deg, 3 m away)
    t = (-10.0 - c[2]) / d_world[..., 2]
    np.testing.assert_allclose(depth, t, atol=1e-4)
    rng = t * np.linalg.norm(d_cam, axis=-1)
    assert np.abs(depth - rng).max() > 0.5  # range depth would differ strongly at the corners


def _first_hit_triangle(origin, dirs, tris):
    """(R,) index of the first triangle each ray hits (-1: none), brute force."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(dirs[:, None, :], e2[None])
    det = np.einsum("tk,rtk->rt", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = origin - tris[:, 0]
        u = np.einsum("tk,rtk->rt", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("rk,tk->rt", dirs, q) * inv
        t = np.einsum("tk,tk->t", e2, q)[None] * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    t = np.where(ok, t, np.inf)
    best = np.argmin(t, axis=1)
    return np.where(np.isfinite(t[np.arange(len(t)), best]), best, -1)


def test_instance_ids_match_the_box_each_ray_hits():
    a = box([-1.0, 1.0, -5.0], [1.0, 2.0, 1.0])  # front face at z = -4.5
    b = box([1.5, 0.5, -6.0], [1.0, 1.0, 1.0])  # front face at z = -5.5
    scene = scene_from_parts(room_parts(20.0, 20.0, 10.0) + [(a, 3, "couch"), (b, 7, "table")])
    renderer = Renderer(scene)
    c = np.array([0.0, 1.0, 0.0])
    T = camera_pose_habitat(c, 0.0)
    intr = CameraIntrinsics.from_hfov(90.0, 160, 120)
    depth, ids, _ = renderer.render(intr, T, 0.0, 20.0)
    u, v = np.meshgrid(np.arange(160) + 0.5, np.arange(120) + 0.5)
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1) @ T[:3, :3].T

    def front_face_hit(z, lo, hi):
        t = (z - c[2]) / d[..., 2]
        p = c + t[..., None] * d
        inside = (p[..., 0] > lo[0]) & (p[..., 0] < hi[0]) & (p[..., 1] > lo[1]) & (p[..., 1] < hi[1])
        return inside, t

    in_a, t_a = front_face_hit(-4.5, (-1.5, 0.0), (-0.5, 2.0))
    in_b, t_b = front_face_hit(-5.5, (1.0, 0.0), (2.0, 1.0))
    assert in_a.sum() > 100 and in_b.sum() > 50
    assert (ids[in_a] == 3).all() and (ids[in_b] == 7).all()
    np.testing.assert_allclose(depth[in_a], t_a[in_a], atol=1e-4)
    # every pixel against an independent ray caster: Moller-Trumbore in numpy over all triangles
    tri = _first_hit_triangle(c, d.reshape(-1, 3), scene.vertices[scene.faces])
    expected = np.where(tri >= 0, scene.face_object_ids[np.maximum(tri, 0)], NO_OBJECT).reshape(ids.shape)
    assert (ids == expected).mean() > 0.999
    assert {3, 7} <= set(np.unique(ids).tolist())


def test_range_clipping_zeroes_depth_but_keeps_ids(big_room):
    T = camera_pose_habitat([0.0, 5.0, -7.0], 0.0)
    near, _, _ = big_room.render(INTR, T, 0.0, 2.5)
    far, _, _ = big_room.render(INTR, T, 3.5, 10.0)
    assert (near == 0).all() and (far == 0).all()
    inside, _, _ = big_room.render(INTR, T, 2.9, 3.1)
    assert (inside > 0).all()


def test_rgb_is_instance_colour_with_lambert_shading():
    a = box([0.0, 1.0, -3.0], [4.0, 4.0, 1.0])
    scene = scene_from_parts(room_parts(20.0, 20.0, 10.0) + [(a, 1, "wall art")], colors={1: (200, 100, 50)})
    renderer = Renderer(scene)
    T = camera_pose_habitat([0.0, 1.0, 0.0], 0.0)
    _, ids, rgb = renderer.render(INTR, T, 0.0, 20.0)
    assert rgb.dtype == np.uint8 and rgb.shape == (48, 64, 3)
    # the face is perpendicular to the view axis: cos = 1 at the centre, cos = 1/|d| off-centre
    centre = rgb[23:25, 31:33].reshape(-1, 3).astype(int)
    assert np.abs(centre - np.array([200, 100, 50])).max() <= 2
    corner_cos = 1.0 / np.linalg.norm([(0.5 - INTR.cx) / INTR.fx, (0.5 - INTR.cy) / INTR.fy, 1.0])
    if ids[0, 0] == 1:
        expected = np.array([200, 100, 50]) * (AMBIENT + (1 - AMBIENT) * corner_cos)
        assert np.abs(rgb[0, 0].astype(int) - expected).max() <= 2


def test_vertex_colours_are_used_where_present():
    from dataclasses import replace

    scene = scene_from_parts(room_parts(20.0, 20.0, 10.0))
    colors = np.tile(np.array([[10, 200, 30]], dtype=np.uint8), (len(scene.vertices), 1))
    renderer = Renderer(replace(scene, vertex_colors=colors))
    _, _, rgb = renderer.render(INTR, camera_pose_habitat([0.0, 5.0, 0.0], 0.3), 0.0, 20.0)
    assert (np.abs(rgb.astype(int) - np.array([10, 200, 30])).max(axis=-1) <= 1).all()


def test_depth_noise_is_seeded_and_has_the_configured_sigma():
    depth = np.full((256, 256), 3.0, dtype=np.float32)
    depth[:8] = 0.0
    noise = DepthNoise(sigma_base=0.0, sigma_quadratic=0.0025, seed=5)
    a = noise.apply(depth, noise.generator())
    b = noise.apply(depth, noise.generator())
    c = noise.apply(depth, DepthNoise(seed=6).generator())
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert (a[:8] == 0).all()
    assert abs(float(np.std(a[8:] - 3.0)) - 0.0025 * 9.0) < 0.001
    drop = DepthNoise(sigma_quadratic=0.0, dropout=0.25, seed=1)
    frac = float((drop.apply(depth, drop.generator())[8:] == 0).mean())
    assert 0.23 < frac < 0.27
    with pytest.raises(ConfigError):
        DepthNoise(dropout=2.0)


def test_rays_equal_open3d_create_rays_pinhole(big_room):
    T = camera_pose_habitat([0.3, 1.2, -0.4], 0.7, pitch=0.2)
    ours = big_room.rays(INTR, T).numpy().copy()
    ref = big_room.caster.rays_pinhole(INTR.K, T, INTR.width, INTR.height).numpy()
    np.testing.assert_allclose(ours, ref, atol=1e-5)
    T2 = camera_pose_habitat([1.0, 1.0, 1.0], -0.3)
    np.testing.assert_allclose(
        big_room.rays(INTR, T2).numpy(), big_room.caster.rays_pinhole(INTR.K, T2, 64, 48).numpy(), atol=1e-5
    )


def test_reused_ray_buffers_hold_each_frames_origin_and_rotation_through_turns_moves_and_row_starts(big_room):
    # the origin columns are rewritten only when the camera moved, the direction columns only when
    # it turned or tilted, either when rows above those written are needed: every sequence of
    # frames must give the rays a fresh renderer gives for the last one
    fresh = Renderer(big_room.scene)
    poses = [([0.3, 1.2, -0.4], 0.7, 0.0), ([0.3, 1.2, -0.4], 1.2, 0.0), ([0.5, 1.2, -0.4], 1.2, 0.0),
             ([0.5, 1.2, -0.4], -0.3, 0.0), ([0.5, 1.2, -0.4], -0.3, 0.5236), ([0.7, 1.2, -0.4], -0.3, 0.5236)]
    for stride, starts in ((1, (0, 10, 3, 0, 0, 4)), (2, (5, 0, 7, 2, 2, 1))):
        for (pos, heading, pitch), r0 in zip(poses * 2, starts * 2, strict=True):
            T = camera_pose_habitat(pos, heading, pitch)
            ours = big_room.rays(INTR, T, stride, r0).numpy().copy()
            fresh._ray_buffers.clear()
            np.testing.assert_array_equal(ours, fresh.rays(INTR, T, stride, r0).numpy())


def test_a_strided_render_is_the_full_frame_at_those_pixels_bit_for_bit():
    from evaltool.scenes.generator import generate_scene

    r = Renderer(generate_scene(3))
    rng = np.random.default_rng(4)
    lo, hi = r.scene.vertices.min(0), r.scene.vertices.max(0)
    for intr, max_depth in ((CameraIntrinsics.from_hfov(90.0, 256, 256), 10.0), (CameraIntrinsics.from_hfov(79.0, 640, 480), 5.0)):
        for _ in range(6):
            pos = lo + rng.random(3) * (hi - lo)
            T = camera_pose_habitat([pos[0], 1.25, pos[2]], rng.uniform(-math.pi, math.pi), rng.choice([0.0, 0.5236]))
            depth, ids, _ = r.render(intr, T, 0.0, max_depth, with_rgb=False)
            depth, ids = depth.copy(), ids.copy()
            assert (depth > 0).mean() > 0.5  # the view sees the apartment, not the void
            for k in (2, 3, 4):
                d_k, ids_k, rgb_k = r.render(intr, T, 0.0, max_depth, with_rgb=False, stride=k)
                assert rgb_k is None and d_k.shape == depth[::k, ::k].shape
                np.testing.assert_array_equal(d_k, depth[::k, ::k])
                np.testing.assert_array_equal(ids_k, ids[::k, ::k])
                for r0 in (1, d_k.shape[0] // 2, d_k.shape[0] - 1):  # only the rows from r0 down
                    d_r, ids_r, _ = r.render(intr, T, 0.0, max_depth, with_rgb=False, stride=k, row_start=r0)
                    np.testing.assert_array_equal(d_r, depth[r0 * k :: k, ::k])
                    np.testing.assert_array_equal(ids_r, ids[r0 * k :: k, ::k])
                d_n, ids_n, rgb_n = r.render(intr, T, 0.0, max_depth, with_rgb=False, stride=k, with_ids=False)
                assert ids_n is None and rgb_n is None
                np.testing.assert_array_equal(d_n, d_k)
            with pytest.raises(ValueError, match="row_start"):
                r.render(intr, T, 0.0, max_depth, with_rgb=False, stride=2, row_start=intr.height)


def test_cast_threads_are_given_and_do_not_change_the_frame(big_room):
    T = camera_pose_habitat([0.3, 1.2, -0.4], 0.7, pitch=0.2)
    assert big_room.caster.threads == 0  # open3d's default: every core
    depth, ids, _ = big_room.render(INTR, T, 0.0, 10.0, with_rgb=False)
    depth, ids = depth.copy(), ids.copy()
    one = Renderer(big_room.scene, threads=1)
    assert one.caster.threads == 1
    d1, ids1, _ = one.render(INTR, T, 0.0, 10.0, with_rgb=False)
    np.testing.assert_array_equal(d1, depth)
    np.testing.assert_array_equal(ids1, ids)
