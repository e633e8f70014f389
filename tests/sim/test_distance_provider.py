import numpy as np
import pytest

from evaltool.errors import ConfigError, SceneError, SimulationError
from evaltool.metrics.distance import DISTANCES, make_distance
from evaltool.scenes.export import export_scene
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.geodesic import geodesic_distance
from evaltool.sim.navigable import compute_navigable_map
from tests.sim.factories import box, episode, room_parts, scene_from_parts

ROOM = dict(size_x=6.02, size_z=8.02, thickness=0.12)


@pytest.fixture(scope="module")
def scenes_root(tmp_path_factory):
    wall = box([-1.0, 1.25, 0.005], [4.02, 2.5, 0.04])
    scene = scene_from_parts(room_parts(**ROOM) + [(wall, NO_OBJECT, "wall")], scene_id="gen/test/wall_room.glb")
    root = tmp_path_factory.mktemp("scenes")
    export_scene(scene, root / "gen" / "test" / "wall_room.glb")
    return root, scene


def test_geodesic_provider_is_registered_by_importing_evaltool_sim():
    import evaltool.sim  # noqa: F401

    assert "geodesic" in DISTANCES


def test_provider_uses_the_geodesic_of_the_episode_scene(scenes_root):
    root, scene = scenes_root
    provider = make_distance(f"geodesic:{root}")
    assert provider.spec == f"geodesic:{root}"
    start, goal = np.array([-0.3, 0.0, -1.5]), np.array([-0.3, 0.0, 1.5])
    ep = episode(start, goal, scene_id="gen/test/wall_room.glb")
    d = provider.to_goal(ep, np.stack([start, goal, [-0.3, 0.0, -0.5]]))
    direct = compute_navigable_map(scene, start=start)
    assert d[0] == pytest.approx(geodesic_distance(direct, start, goal), abs=1e-4)  # GLB stores float32
    assert d[0] > 4.0  # the straight line through the wall is 3 m
    assert d[1] < 0.04
    assert provider.navmap(ep) is provider.navmap(ep)  # cached per scene and component


def test_provider_errors_name_the_problem(scenes_root, tmp_path):
    root, _ = scenes_root
    with pytest.raises(ConfigError, match="needs a scenes root"):
        make_distance("geodesic")
    with pytest.raises(ConfigError, match="not a directory"):
        make_distance(f"geodesic:{tmp_path / 'nope'}")
    provider = make_distance(f"geodesic:{root}")
    with pytest.raises(SceneError, match="unknown scene id"):
        provider.to_goal(episode([0, 0, 0], [1, 0, 1], scene_id="gen/test/missing.glb"), np.zeros((1, 3)))
    outside = episode([2.99, 0.0, 0.0], [0.0, 0.0, 1.0], scene_id="gen/test/wall_room.glb", episode_id="42")
    with pytest.raises(SimulationError, match="record 42: scene gen/test/wall_room.glb: start .* outside navigable"):
        provider.to_goal(outside, np.zeros((1, 3)))
