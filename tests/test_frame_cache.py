import dataclasses

import numpy as np
import pytest

from evaltool import frame_cache as fc
from evaltool.data.observation import CameraIntrinsics
from evaltool.data.pose import camera_pose_habitat
from evaltool.runs.speed import SpeedConfig
from evaltool.sim.render import Renderer
from evaltool.sim.sparse import SparseFrames
from tests.sim.factories import box, room_parts, scene_from_parts

INTR = CameraIntrinsics.from_hfov(96, 72, 90.0)


@pytest.fixture
def cache():
    """A cache of the default size, as a run makes one for its renderers."""
    return fc.FrameCache(SpeedConfig().frame_cache_bytes)


def _scene():
    return scene_from_parts(room_parts(6.0, 6.0) + [(box((1.0, 0.4, -1.5), (0.6, 0.8, 0.6)), 3, "chair")])


def _counting(renderer: Renderer) -> list:
    """Count the renderer's ``cast_rays`` calls."""
    calls = []
    cast = renderer.caster.cast

    def counted(rays):
        calls.append(1)
        return cast(rays)

    renderer.caster.cast = counted
    return calls


def test_least_recently_used_frames_go_first_within_the_bound():
    cache = fc.FrameCache(3 * 400)  # three arrays of 100 float32
    made = []

    def make(v):
        def f():
            made.append(v)
            return np.full(100, v, dtype=np.float32)
        return f

    for k, v in zip("abc", (1, 2, 3), strict=True):
        cache.get(k, make(v))
    a = cache.get("a", make(10))  # a hit: "a" becomes the most recent
    assert made == [1, 2, 3] and a[0] == 1 and not a.flags.writeable
    cache.get("d", make(4))  # over the bound: evicts "b", the least recently used
    assert len(cache) == 3 and cache.bytes == 1200
    assert cache.get("a", make(11))[0] == 1 and cache.get("c", make(12))[0] == 3  # kept
    assert cache.get("b", make(5))[0] == 5  # made again (and evicts "d")
    assert cache.get("d", make(6))[0] == 6
    assert made == [1, 2, 3, 4, 5, 6]
    assert (cache.hits, cache.misses) == (3, 6) and cache.counts == {"frame": [6, 3]}
    cache.get("e", make(7), kind="map frame")  # counted apart
    assert cache.counts == {"frame": [6, 3], "map frame": [1, 0]}
    assert cache.kind_counts() == (6, 3) and cache.kind_counts("map frame") == (1, 0)
    assert cache.kind_counts("never") == (0, 0) and "never" not in cache.counts  # reading adds no kind
    cache.clear()
    assert len(cache) == 0 and cache.bytes == 0


def test_an_array_over_the_bound_or_a_zero_bound_stores_nothing():
    big = fc.FrameCache(100)
    out = big.get("k", lambda: np.zeros(200, dtype=np.float32))
    assert out.flags.writeable and len(big) == 0 and big.bytes == 0
    off = fc.FrameCache(0)
    made = []
    for _ in range(3):
        off.get("k", lambda: made.append(1) or np.zeros(4, dtype=np.float32))
    assert len(made) == 3 and len(off) == 0 and (off.hits, off.misses) == (0, 3) and off.counts == {"frame": [3, 0]}


def test_a_sparse_frame_cast_again_comes_from_the_cache_bit_for_bit(cache):
    scene = _scene()
    r = Renderer(scene, cache=cache)
    calls = _counting(r)
    T = camera_pose_habitat([0.2, 1.2, 0.4], 0.6, pitch=0.1)
    first, ids, rgb = r.render(INTR, T, 0.0, 10.0, with_rgb=False, stride=2, row_start=3, with_ids=False)
    assert ids is None and rgb is None and not first.flags.writeable
    again, _, _ = r.render(INTR, T.copy(), 0.0, 10.0, with_rgb=False, stride=2, row_start=3, with_ids=False)
    assert again is first and len(calls) == 1
    assert cache.kind_counts() == (1, 1)  # the renderer's own cache, nothing process-wide
    # without a cache: the same bits
    plain = Renderer(scene)
    fresh, _, _ = plain.render(INTR, T, 0.0, 10.0, with_rgb=False, stride=2, row_start=3, with_ids=False)
    assert fresh.flags.writeable
    np.testing.assert_array_equal(fresh.view(np.uint32), first.view(np.uint32))


def test_any_other_pose_stride_row_range_or_renderer_is_cast_anew(cache):
    scene = _scene()
    r = Renderer(scene, cache=cache)
    calls = _counting(r)
    T = camera_pose_habitat([0.2, 1.2, 0.4], 0.6)
    base = dict(with_rgb=False, with_ids=False)
    r.render(INTR, T, 0.0, 10.0, stride=2, **base)
    turned = camera_pose_habitat([0.2, 1.2, 0.4], np.nextafter(0.6, 1.0))  # one ulp of heading
    variants = [
        (INTR, turned, 0.0, 10.0, 2, 0),
        (INTR, T, 0.0, 10.0, 3, 0),
        (INTR, T, 0.0, 10.0, 2, 1),
        (INTR, T, 0.5, 10.0, 2, 0),
        (INTR, T, 0.0, 5.0, 2, 0),
        (CameraIntrinsics.from_hfov(96, 72, 80.0), T, 0.0, 10.0, 2, 0),
    ]
    for intr, pose, lo, hi, k, r0 in variants:
        got, _, _ = r.render(intr, pose, lo, hi, stride=k, row_start=r0, **base)
        want, _, _ = r.render(intr, pose, lo, hi, stride=k, row_start=r0, with_rgb=False)  # ids: never cached
        np.testing.assert_array_equal(got, want)
    assert len(calls) == 1 + 2 * len(variants)
    other = Renderer(scene, cache=cache)  # another renderer (another mesh, as far as the cache knows): its own frames
    other_calls = _counting(other)
    other.render(INTR, T, 0.0, 10.0, stride=2, **base)
    assert len(other_calls) == 1
    # a full frame (ids or RGB) is always cast
    r.render(INTR, T, 0.0, 10.0, stride=2, with_rgb=False)
    r.render(INTR, T, 0.0, 10.0, stride=1)
    assert len(calls) == 3 + 2 * len(variants)


def _walk(env, actions):
    """The observations of a reset and then of each action."""
    frames = [env.reset()]
    for a in actions:
        frames.append(env.step(a))
    return frames


def test_a_noiseless_sparse_frame_carries_its_key_and_the_map_takes_its_points_from_the_cache(cache):
    """Maps fed the same sparse frames with their keys (the second from the cache) and without (always
    computed) hold the same cells and give the same counts; a noisy frame has no key."""
    from evaltool.data.actions import Action
    from evaltool.geometry.config import MapConfig
    from evaltool.geometry.obstacle_map import ObstacleMap
    from evaltool.sim.env import SimEnv
    from evaltool.sim.navigable import compute_navigable_map
    from evaltool.sim.render import DepthNoise
    from tests.sim.factories import episode

    scene = _scene()
    navmap = compute_navigable_map(scene, agent_radius=0.1, agent_height=1.5)
    ep = episode([-1.5, 0.0, 1.5], [1.5, 0.0, -1.5], heading=0.3)
    renderer = Renderer(scene, cache=cache)
    env = SimEnv(scene, ep, "r2r", navmap=navmap, renderer=renderer, render_rgb=False, frames=SparseFrames(2, (1.5, 0.1)))
    actions = [Action.LEFT, Action.FORWARD, Action.FORWARD, Action.RIGHT, Action.RIGHT, Action.FORWARD, Action.LEFT]
    frames = _walk(env, actions)
    keys = [f.extras["frame_key"] for f in frames]
    assert len(set(keys)) == len(keys)  # every action changed the pose
    assert all(k.cache is cache for k in keys)  # the map keeps its products where the renderer keeps frames
    hits = cache.hits
    again = _walk(env, actions)  # the same poses: the same keys, the frames from the cache
    assert cache.hits - hits == len(frames)
    assert [f.extras["frame_key"] for f in again] == keys
    assert all(a.depth.tobytes() == b.depth.tobytes() for a, b in zip(frames, again, strict=True))

    cfg = MapConfig(depth_stride=2)
    plain, first, second = ObstacleMap(cfg), ObstacleMap(cfg), ObstacleMap(cfg)
    stats = {"plain": [], "first": [], "second": []}
    for f in frames:
        keyless = dataclasses.replace(f, extras={k: v for k, v in f.extras.items() if k != "frame_key"})
        stats["plain"].append(plain.update(keyless))
        stats["first"].append(first.update(f))
    hits = cache.hits
    for f in again:
        stats["second"].append(second.update(f))
    assert cache.hits - hits == len(frames)  # each frame's map product ("first" computed and kept them)
    assert stats["plain"] == stats["first"] == stats["second"]
    for m in (first, second):
        assert m.frame == plain.frame
        np.testing.assert_array_equal(m.hits, plain.hits)
        np.testing.assert_array_equal(m.explored_raw, plain.explored_raw)
    # another floor height is another product
    before = cache.misses
    ObstacleMap(cfg).update(frames[0], floor_height=0.05)
    assert cache.misses == before + 1

    noisy = SimEnv(scene, ep, "r2r", navmap=navmap, renderer=renderer, render_rgb=False, frames=SparseFrames(2),
                   noise=DepthNoise(seed=3))
    assert "frame_key" not in noisy.reset().extras
    uncached = SimEnv(scene, ep, "r2r", navmap=navmap, render_rgb=False, frames=SparseFrames(2))  # a renderer of no cache
    assert "frame_key" not in uncached.reset().extras
