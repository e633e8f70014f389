import os
import pickle

import numpy as np
import pytest

from evaltool.scenes.export import export_scene
from evaltool.scenes.resolve import open_scene
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.geodesic import distance_field, distances_to_goal
from evaltool.sim.navigable import compute_navigable_map
from evaltool.sim.scene_cache import SceneCache
from tests.sim.factories import box, room_parts, scene_from_parts

SCENE_ID = "gen/test/wall_room.glb"
START, GOAL = np.array([-0.3, 0.0, -1.5]), np.array([-0.3, 0.0, 1.5])


@pytest.fixture()
def root(tmp_path):
    wall = box([-1.0, 1.25, 0.005], [4.02, 2.5, 0.04])
    scene = scene_from_parts(room_parts(size_x=6.02, size_z=8.02, thickness=0.12) + [(wall, NO_OBJECT, "wall")],
                             scene_id=SCENE_ID)
    export_scene(scene, tmp_path / "gen" / "test" / "wall_room.glb")
    return tmp_path


def load(root, **kw):
    cache = SceneCache(root, **kw)
    scene = cache.scene(SCENE_ID)
    navmap = cache.navigable_map(scene, START, 0.1, 1.5)
    cache.prepare_goals(navmap, [GOAL])
    return cache, scene, navmap


def test_a_warm_cache_gives_what_the_direct_computation_gives(root):
    cold, scene1, nav1 = load(root)
    assert cold.misses == {"scene": 1, "floor": 1, "field": 1} and cold.hits == {"scene": 0, "floor": 0, "field": 0}
    warm, scene2, nav2 = load(root)
    assert warm.hits == {"scene": 1, "floor": 1, "field": 1} and warm.misses == {"scene": 0, "floor": 0, "field": 0}
    direct_scene = open_scene(SCENE_ID, root)
    direct = compute_navigable_map(direct_scene, 0.1, 1.5, start=START)
    for a in (scene1, scene2):
        assert a.scene_id == direct_scene.scene_id and a.floor_heights == direct_scene.floor_heights
        assert np.array_equal(a.vertices, direct_scene.vertices) and np.array_equal(a.faces, direct_scene.faces)
        assert a.objects.keys() == direct_scene.objects.keys()
    for nav in (nav1, nav2):
        assert nav.frame == direct.frame and nav.floor_height == direct.floor_height
        assert np.array_equal(nav.grid, direct.grid) and np.array_equal(nav.all_components, direct.all_components)
    # the field read back is the solved one, bit for bit, and the distances follow from it
    assert np.array_equal(distance_field(nav2, GOAL), distance_field(direct, GOAL))
    pts = np.stack([START, [-0.3, 0.0, -0.5], [1.0, 0.0, 2.0]])
    assert np.array_equal(distances_to_goal(nav2, pts, GOAL), distances_to_goal(direct, pts, GOAL))
    assert distances_to_goal(nav2, START, GOAL)[0] > 4.0  # around the wall, not through it


def test_a_changed_mesh_file_is_a_new_key_and_rebuilt(root):
    load(root)
    mesh = root / "gen" / "test" / "wall_room.glb"
    st = mesh.stat()
    os.utime(mesh, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    again, _, _ = load(root)
    assert again.misses == {"scene": 1, "floor": 1, "field": 1}


def test_truncated_or_foreign_cache_files_are_rebuilt_never_trusted(root, tmp_path):
    cache, _, _ = load(root)
    files = sorted(cache.dir.rglob("*"))
    scene_file = next(p for p in files if p.name.endswith(".scene.pkl"))
    floor_file = next(p for p in files if p.suffix == ".npz" and ".floor-" in p.name)
    floor_file.write_bytes(floor_file.read_bytes()[:50])

    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned > " + str(tmp_path / "pwned"),))

    scene_file.write_bytes(pickle.dumps(Evil()))
    again, scene, nav = load(root)
    assert not (tmp_path / "pwned").exists()
    assert again.misses["scene"] == 1 and again.misses["floor"] == 1
    assert scene.scene_id == SCENE_ID and nav.grid.any()
    assert load(root)[0].hits == {"scene": 1, "floor": 1, "field": 1}  # the rebuilt files are good


def test_disabled_cache_writes_nothing(root):
    cache, _, nav = load(root, enabled=False)
    assert not cache.dir.exists() and nav.grid.any()
