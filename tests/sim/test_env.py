import math

import numpy as np
import pytest

import evaltool.metrics.navigation  # noqa: F401  (registers the navigation metrics)
from evaltool.data.actions import Action
from evaltool.data.observation import Observation
from evaltool.errors import SimulationError
from evaltool.metrics.context import MetricContext
from evaltool.metrics.distance import EuclideanDistance
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.env import SimEnv
from evaltool.sim.geodesic import geodesic_distance
from evaltool.sim.navigable import compute_navigable_map
from evaltool.sim.render import DepthNoise
from evaltool.sim.sparse import SparseFrames
from tests.sim.factories import box, box_room, episode, room_parts, scene_from_parts

ROOM = dict(size_x=6.02, size_z=8.02, thickness=0.12)


@pytest.fixture(scope="module")
def room():
    return box_room(**ROOM)


@pytest.fixture(scope="module")
def room_map(room):
    return compute_navigable_map(room, agent_radius=0.1, agent_height=1.5)


def test_observation_follows_the_preset_and_the_pose(room, room_map):
    env = SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map)
    obs = env.reset()
    assert obs.depth.shape == (256, 256) and obs.rgb.shape == (224, 224, 3) and type(obs) is Observation
    truth = env.truth_frame()  # privileged: the same frame with its instance image
    assert truth.instance_ids.shape == (256, 256) and truth.public().depth is obs.depth
    assert env.rendered_truth() is truth
    np.testing.assert_allclose(obs.T_world_camera[:3, 3], [0.0, 1.5, 2.0])
    assert obs.depth[128, 128] == pytest.approx(6.01, abs=1e-4)  # the z = -4.01 wall, 6.01 m ahead
    assert obs.agent_heading == 0.0 and obs.extras["rgb_intrinsics"].width == 224
    rxr = SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "rxr")
    o = rxr.reset()
    assert o.depth.shape == (480, 640) and o.depth[240, 320] == 0.0  # 6.01 m is beyond rxr's 5 m
    o = rxr.step(Action.LOOK_DOWN)
    assert o.T_world_camera[1, 2] == pytest.approx(-math.sin(math.radians(30)))  # optical axis tilts down
    with pytest.raises(SimulationError, match="preset 'r2r' has no LOOK_UP"):
        env.step(Action.LOOK_UP)


def test_forward_and_turns_follow_the_vln_ce_conventions(room, room_map):
    env = SimEnv(room, episode([0.0, 0.0, 0.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map)
    env.reset()
    env.act(Action.FORWARD)
    np.testing.assert_allclose(env.position, [0.0, 0.0, -0.25], atol=1e-12)  # heading 0 faces -Z
    for _ in range(6):
        env.act(Action.LEFT)  # 6 x 15 deg = 90 deg left: faces -X
    env.act(Action.FORWARD)
    np.testing.assert_allclose(env.position, [-0.25, 0.0, -0.25], atol=1e-12)
    assert env.heading == pytest.approx(math.pi / 2)


def test_wall_hit_slides_with_sliding_and_stays_without(room, room_map):
    start = np.array([0.0, 0.0, -3.75])  # 0.26 m from the z = -4.01 wall; the map ends ~0.15 m before it
    ep = episode(start, [0.0, 0.0, 0.0], heading=math.pi / 4)  # faces (-x, -z) diagonally into the wall
    slide = SimEnv(room, ep, "r2r", navmap=room_map)
    slide.reset()
    assert slide.act(Action.FORWARD) is True
    moved = slide.position - start
    assert moved[0] == pytest.approx(-0.25 * math.sqrt(0.5), abs=0.03)  # the along-wall part is kept
    assert -0.12 < moved[2] < 0.0 and room_map.is_navigable(slide.position)
    from dataclasses import replace

    from evaltool.sim.presets import get_preset

    stay = SimEnv(room, ep, replace(get_preset("r2r"), allow_sliding=False), navmap=room_map)
    stay.reset()
    assert stay.act(Action.FORWARD) is True
    np.testing.assert_array_equal(stay.position, start)
    assert stay.trajectory().extras["collisions"].tolist() == [False, True]
    free = SimEnv(room, episode([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), "rxr")
    free.reset()
    assert free.act(Action.FORWARD) is False


def test_500_step_limit_ends_the_episode_without_stop(room, room_map):
    env = SimEnv(room, episode([0.0, 0.0, 0.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map)
    env.reset()
    for _ in range(499):
        env.act(Action.LEFT)
    assert not env.done
    env.act(Action.RIGHT)
    assert env.done
    with pytest.raises(SimulationError, match="500-step limit"):
        env.act(Action.STOP)
    traj = env.trajectory()
    assert traj.num_actions == 500 and len(traj.positions) == 501 and not traj.stop_called
    assert traj.extras["actions"][-1] == int(Action.RIGHT)


def test_goto_drives_around_a_wall_and_the_metrics_score_the_run():
    wall = box([-1.0, 1.25, 0.005], [4.02, 2.5, 0.04])
    scene = scene_from_parts(room_parts(**ROOM) + [(wall, NO_OBJECT, "wall")])
    start, goal = np.array([-0.3, 0.0, -1.5]), np.array([-0.3, 0.0, 1.5])
    env = SimEnv(scene, episode(start, goal), "r2r")
    env.reset()
    result = env.goto(goal)
    assert result.reached and result.distance <= 0.125
    env.step(Action.STOP)
    traj = env.trajectory()
    assert len(traj.positions) == traj.num_actions + 1 == result.actions + 2
    assert env.navmap.is_navigable(traj.positions).all()
    assert traj.positions[:, 0].max() > 1.01  # went around the wall end
    geo = geodesic_distance(env.navmap, start, goal)
    assert traj.distance_to_goal[0] == pytest.approx(geo)
    assert traj.distance_to_goal[-1] < 0.15
    walked = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1).sum()
    assert geo <= walked + 0.1 and walked < 1.25 * geo
    ctx = MetricContext([env.episode], [traj], EuclideanDistance())
    assert ctx.value("sr").tolist() == [1.0]
    assert ctx.value("ne")[0] == pytest.approx(traj.distance_to_goal[-1])
    assert ctx.value("spl")[0] == pytest.approx(geo / max(geo, walked))


def test_start_outside_navigable_space_names_episode_and_scene(room, room_map):
    with pytest.raises(SimulationError, match=r"test/box: record 7: .*outside navigable space"):
        SimEnv(room, episode([2.99, 0.0, 0.0], [0.0, 0.0, 0.0], episode_id="7"), "r2r")
    with pytest.raises(SimulationError, match=r"record 8: start .* outside navigable space of scene test/box"):
        SimEnv(room, episode([2.99, 0.0, 0.0], [0.0, 0.0, 0.0], episode_id="8"), "r2r", navmap=room_map)


def test_depth_noise_repeats_after_reset(room, room_map):
    env = SimEnv(room, episode([0.0, 0.0, 0.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map,
                 noise=DepthNoise(sigma_quadratic=0.003, seed=3))
    a = env.reset().depth
    b = env.reset().depth
    np.testing.assert_array_equal(a, b)
    assert 0.0 < float(np.abs(a[a > 0] - env.renderer.render(env.preset.depth_intrinsics, env.camera_pose(),
                                                                0.0, 10.0, with_rgb=False)[0][a > 0]).mean())


def test_goto_reaches_random_waypoints_in_a_generated_apartment():
    from evaltool.scenes.generator import generate_scene

    scene = generate_scene(0)
    env_map = compute_navigable_map(scene, agent_radius=0.1, agent_height=1.5)
    cells = np.argwhere(env_map.grid)
    rng = np.random.default_rng(0)
    for _ in range(8):
        a, b = env_map.cell_centers(cells[rng.choice(len(cells), 2)])
        env = SimEnv(scene, episode(a, b, scene_id=scene.scene_id), "r2r", navmap=env_map)
        env.reset()
        assert env.goto(b).reached
        traj = env.trajectory()
        walked = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1).sum()
        assert walked < 1.1 * geodesic_distance(env_map, a, b) + 0.25
        assert not traj.extras["collisions"].any()


def test_observe_without_rgb_keeps_depth_and_ids(room, room_map):
    ep = episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0])
    full_env, bare_env = SimEnv(room, ep, "r2r", navmap=room_map), SimEnv(room, ep, "r2r", navmap=room_map, render_rgb=False)
    full, bare = full_env.reset(), bare_env.reset()
    assert bare.rgb is None
    np.testing.assert_array_equal(bare.depth, full.depth)
    np.testing.assert_array_equal(bare_env.truth_frame().instance_ids, full_env.truth_frame().instance_ids)


def _noisy_pair(seed: int, stride: int) -> tuple[SimEnv, SimEnv]:
    """Two rxr envs of one episode of generated scene ``seed`` with depth noise: whole frames, and
    sparse frames at ``stride``."""
    from evaltool.scenes.generator import generate_scene

    scene = generate_scene(seed)
    nav = compute_navigable_map(scene, agent_radius=0.18, agent_height=0.88)
    a, b = nav.cell_centers(np.argwhere(nav.grid)[[0, -1]])
    ep = episode(a, b, scene_id=scene.scene_id)
    noise = DepthNoise(sigma_quadratic=0.003, dropout=0.05, seed=5)
    return (SimEnv(scene, ep, "rxr", navmap=nav, noise=noise, render_rgb=False),
            SimEnv(scene, ep, "rxr", navmap=nav, noise=noise, render_rgb=False, frames=SparseFrames(stride)))


def test_sparse_frames_are_the_full_frames_at_every_kth_pixel_noise_included():
    full, sparse = _noisy_pair(1, 3)
    frames = [(full.reset(), sparse.reset())]
    assert sparse.rendered_truth().instance_ids is None  # a sparse frame casts no instance ids
    for action in (Action.LEFT, Action.FORWARD, Action.LOOK_DOWN, Action.RIGHT, Action.FORWARD):
        frames.append((full.step(action), sparse.step(action)))
    last_ids = full.truth_frame().instance_ids
    for f, s in frames:
        assert s.extras["frame_stride"] == 3 and s.rgb is None
        np.testing.assert_array_equal(s.depth[::3, ::3], f.depth[::3, ::3])
        mask = np.ones(s.depth.shape, bool)
        mask[::3, ::3] = False
        assert not s.depth[mask].any()  # 0 (invalid) where no ray was cast
        np.testing.assert_array_equal(s.T_world_camera, f.T_world_camera)
    # the whole frame of the last pose, with the same noise draws, and nothing advanced
    whole = sparse.full_observation()
    np.testing.assert_array_equal(whole.depth, frames[-1][0].depth)
    np.testing.assert_array_equal(sparse.truth_frame().instance_ids, last_ids)
    assert sparse.full_observation() is whole and sparse.rendered_truth().public().depth is whole.depth
    np.testing.assert_array_equal(sparse.step(Action.LEFT).depth[::3, ::3], full.step(Action.LEFT).depth[::3, ::3])
    # after an action without observe, the whole frame is that pose's
    sparse.act(Action.LEFT)
    full.act(Action.LEFT)
    np.testing.assert_array_equal(sparse.full_observation().depth, full.observe().depth)


def test_a_frame_of_some_objects_is_the_whole_frame_where_it_was_cast():
    """observation_of casts only the window of some objects: the whole frame's depth (noise included)
    and ids there, 0 / -1 elsewhere; the whole frame after it is the same as without it, and so is
    everything after (the noise generator did not advance)."""
    ref, env = _noisy_pair(2, 2)
    objects = sorted(env.scene.objects)
    partial_seen = 0
    pairs = [(ref.reset(), env.reset())]
    for action in (Action.LEFT, Action.FORWARD, Action.LEFT, Action.LEFT, Action.FORWARD, Action.RIGHT):
        pairs.append((ref.step(action), env.step(action)))
        whole = ref.truth_frame()
        some = objects[len(pairs) % len(objects) :][:3]
        part = env.observation_of(some)
        if part.extras.get("partial"):
            partial_seen += 1
            for oid in some:  # every pixel of the asked objects was cast, with the whole frame's depth
                shown = whole.instance_ids == oid
                np.testing.assert_array_equal(part.instance_ids[shown], oid)
                np.testing.assert_array_equal(part.depth[shown], whole.depth[shown])
            cast = part.depth != 0
            np.testing.assert_array_equal(part.depth[cast], whole.depth[cast])
            np.testing.assert_array_equal(part.instance_ids[cast], whole.instance_ids[cast])
            assert part.extras["cast_pixels"] < whole.depth.size
        else:
            np.testing.assert_array_equal(part.depth, whole.depth)
        if len(pairs) % 2:  # the whole frame after a partial one is the whole frame
            w = env.truth_frame()
            np.testing.assert_array_equal(w.depth, whole.depth)
            np.testing.assert_array_equal(w.instance_ids, whole.instance_ids)
            assert not w.extras.get("partial") and env.observation_of(some) is w
            assert env.full_observation().depth is w.depth
    assert partial_seen >= 3
    np.testing.assert_array_equal(env.step(Action.FORWARD).depth[::2, ::2], ref.step(Action.FORWARD).depth[::2, ::2])
    # a full-frame env has nothing to leave out
    assert ref.observation_of(objects[:1]) is ref.truth_frame()


@pytest.mark.parametrize("preset, stride", [("r2r", 1), ("r2r", 2), ("rxr", 2)])
def test_a_frame_ceiling_leaves_out_only_rows_the_obstacle_map_ignores(preset, stride):
    """Rows whose rays can only give points at or above the map's z_max (or nearer than its min_depth)
    are not cast; the obstacle map built from such frames is the map of whole frames, cell for cell."""
    from evaltool.geometry.config import MapConfig
    from evaltool.geometry.obstacle_map import ObstacleMap
    from evaltool.scenes.generator import generate_scene
    from evaltool.sim.presets import get_preset

    scene = generate_scene(2)
    p = get_preset(preset)
    nav = compute_navigable_map(scene, agent_radius=p.agent_radius, agent_height=p.agent_height)
    a, b = nav.cell_centers(np.argwhere(nav.grid)[[0, -1]])
    ep = episode(a, b, scene_id=scene.scene_id)
    cfg = MapConfig(z_max=p.agent_height, agent_radius=p.agent_radius, min_depth=0.05, max_depth=p.max_depth,
                    depth_stride=stride)
    noise = DepthNoise(sigma_quadratic=0.003, dropout=0.05, seed=5)
    whole = SimEnv(scene, ep, preset, navmap=nav, noise=noise, render_rgb=False)
    culled = SimEnv(scene, ep, preset, navmap=nav, noise=noise, render_rgb=False, frames=SparseFrames(stride, (cfg.z_max, cfg.min_depth)))
    maps = ObstacleMap(cfg), ObstacleMap(cfg)
    pairs = [(whole.reset(), culled.reset())]
    looks = p.tilt_angle > 0
    actions = (Action.LEFT, Action.FORWARD, Action.LOOK_DOWN, Action.RIGHT, Action.LOOK_UP, Action.LOOK_UP,
               Action.FORWARD, Action.LEFT)
    for action in actions if looks else [a for a in actions if a not in (Action.LOOK_UP, Action.LOOK_DOWN)]:
        pairs.append((whole.step(action), culled.step(action)))
    rows_from = []
    for w, c in pairs:
        r0 = c.extras["rows_from"]
        rows_from.append(r0)
        assert c.extras["sparse"] and not c.depth[:r0].any()
        np.testing.assert_array_equal(c.depth[r0::stride, ::stride], w.depth[r0::stride, ::stride])
        # what was left out can only be ignored by the map: valid depths there give points at or above z_max
        T, floor = w.T_world_camera, w.agent_position[1]
        v, u = np.nonzero(w.depth[:r0] >= cfg.min_depth)
        z = w.depth[:r0][v, u].astype(float)
        x, y = (u + 0.5 - w.intrinsics.cx) / w.intrinsics.fx * z, (v + 0.5 - w.intrinsics.cy) / w.intrinsics.fy * z
        assert (T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3] - floor >= cfg.z_max).all()
        for m, obs in zip(maps, (w, c), strict=True):
            m.update(obs)
    assert max(rows_from) > 0.4 * whole.preset.depth_intrinsics.height  # about the upper half of a level view
    assert min(rows_from) < max(rows_from) or not looks  # looking down or up moves the horizon
    for layer in ("obstacles", "explored", "navigable"):
        np.testing.assert_array_equal(getattr(maps[0], layer), getattr(maps[1], layer))
    # the whole frame at a decision is still whole
    np.testing.assert_array_equal(culled.full_observation().depth, pairs[-1][0].depth)


@pytest.mark.parametrize("bad", [(1.5,), ("a", 0.1), (1.5, -0.1), (float("nan"), 0.1), 3])
def test_frame_ceiling_is_checked(room, room_map, bad):
    with pytest.raises(SimulationError, match="frame_ceiling"):
        SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map, render_rgb=False, frames=SparseFrames(ceiling=bad))
    with pytest.raises(SimulationError, match="render_rgb=False"):
        SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map, frames=SparseFrames(ceiling=(1.5, 0.05)))


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "3"])
def test_frame_stride_must_be_a_positive_integer(room, room_map, bad):
    with pytest.raises(SimulationError, match="frame_stride"):
        SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map, render_rgb=False, frames=SparseFrames(bad))


def test_sparse_frames_render_no_rgb(room, room_map):
    with pytest.raises(SimulationError, match="render_rgb=False"):
        SimEnv(room, episode([0.0, 0.0, 2.0], [0.0, 0.0, -2.0]), "r2r", navmap=room_map, frames=SparseFrames(2))
