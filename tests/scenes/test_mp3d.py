"""MP3D scans (semantic PLY + .house) written in habitat's layout load into the labelled Scene model."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.errors import SceneError
from evaltool.scenes.loaders import load_scene
from evaltool.scenes.meshfiles import z_up_to_habitat
from evaltool.scenes.mp3d import Z_UP_TO_HABITAT, Mp3dConfig, load_mp3d_scene, read_house
from evaltool.scenes.resolve import open_scene, resolve_scene_path
from evaltool.scenes.scene import NO_OBJECT
from tests.scenes.scans import OBJECTS, ROOM, expected_center, house_text, write_mp3d_scan

SCAN = "synthScan01"


@pytest.fixture(scope="module")
def scan_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("scans")
    write_mp3d_scan(root / "mp3d", SCAN)
    return root


@pytest.fixture(scope="module")
def scene(scan_root):
    return open_scene(f"mp3d/{SCAN}/{SCAN}.glb", scan_root)


def test_z_up_to_habitat_is_habitats_rotation():
    # habitat: quatf::FromTwoVectors(-Z, gravity = -Y): z-up's up (+Z) becomes +Y, +Y becomes -Z
    np.testing.assert_allclose(z_up_to_habitat([[0, 0, 1], [0, 1, 0], [1, 0, 0]]), [[0, 1, 0], [0, 0, -1], [1, 0, 0]])
    np.testing.assert_allclose(Z_UP_TO_HABITAT @ [0.3, -1.2, 2.0], z_up_to_habitat([0.3, -1.2, 2.0]))
    assert np.linalg.det(Z_UP_TO_HABITAT) == pytest.approx(1.0)  # a rotation: box axes stay right-handed


def test_scan_loads_from_the_semantic_ply_with_house_categories(scene):
    assert scene.source.endswith(f"{SCAN}_semantic.ply") and scene.scene_id == f"mp3d/{SCAN}/{SCAN}.glb"
    # the sofa/bed/counter/nightstand, mapped: sofa -> couch, kitchen#counter -> kitchen counter,
    # night#stand -> nightstand; wall and floor are structure
    assert {i: o.category for i, o in scene.objects.items()} == {2: "couch", 3: "bed", 4: "kitchen counter", 5: "nightstand"}
    ids, counts = np.unique(scene.face_object_ids, return_counts=True)
    assert ids.tolist() == [NO_OBJECT, 2, 3, 4, 5] and counts[1:].tolist() == [12, 12, 12, 12]
    assert scene.floor_heights == pytest.approx((0.0,), abs=1e-6)


def test_coordinates_are_habitats_y_up_frame(scene):
    w, d, h = ROOM
    lo, hi = scene.bounds
    # z-up room x in [-0.1, 6.1], y in [-0.1, 4.1], z in [0, 2.5] -> Habitat y in [0, 2.5], z in [-4.1, 0.1]
    np.testing.assert_allclose(lo, [-0.1, 0.0, -(d + 0.1)], atol=1e-5)
    np.testing.assert_allclose(hi, [w + 0.1, h, 0.1], atol=1e-5)
    for oid in (2, 3, 4, 5):
        np.testing.assert_allclose(scene.objects[oid].center, expected_center(oid), atol=1e-5)
    sofa = scene.objects[2]
    np.testing.assert_allclose(sofa.extents, [1.8, 0.8, 0.8], atol=1e-6)  # 2 x the .house half sizes


def test_oriented_box_turns_with_the_frame(scene):
    bed = scene.objects[3]  # yawed 30 deg about z-up's +Z
    a0 = bed.rotation[:, 0]
    np.testing.assert_allclose(a0, [np.cos(np.pi / 6), 0.0, -np.sin(np.pi / 6)], atol=1e-6)
    np.testing.assert_allclose(bed.rotation[:, 2], [0.0, 1.0, 0.0], atol=1e-6)  # a0 x a1 = up
    np.testing.assert_allclose(bed.rotation.T @ bed.rotation, np.eye(3), atol=1e-6)
    # every bed vertex lies inside its oriented box
    pts = scene.vertices[scene.faces[scene.face_object_ids == 3].ravel()]
    local = (pts - bed.center) @ bed.rotation
    assert (np.abs(local) <= bed.extents / 2 + 1e-5).all()


def test_rooms_from_regions(scene):
    assert set(scene.rooms) == {"living room", "bedroom"}
    # living room: z-up x in [0, 3.2], y in [0, 4] -> plane (X2 = -z = y_src, Y2 = -x)
    np.testing.assert_allclose(scene.rooms["living room"], [[0.0, -3.2], [4.0, 0.0]], atol=1e-6)
    assert scene.objects[2].room == "living room" and scene.objects[3].room == "bedroom"


def test_per_vertex_object_ids_give_the_same_faces(tmp_path, scene):
    d = write_mp3d_scan(tmp_path, SCAN, per_vertex=True, glb=False)
    s = load_scene(d / f"{SCAN}_semantic.ply")
    np.testing.assert_array_equal(s.face_object_ids, scene.face_object_ids)
    assert {i: o.category for i, o in s.objects.items()} == {i: o.category for i, o in scene.objects.items()}


def test_resolver_finds_the_semantic_ply_without_the_glb(tmp_path):
    write_mp3d_scan(tmp_path / "mp3d", SCAN, glb=False)
    path = resolve_scene_path(f"mp3d/{SCAN}/{SCAN}.glb", tmp_path / "mp3d")
    assert path.name == f"{SCAN}_semantic.ply"


def test_instance_image_shows_house_object_ids(scene):
    from evaltool.sim.env import SimEnv
    from tests.factories import make_episode

    # identity start rotation faces -Z: from z = -1.5 towards the sofa at z = -3.3, 1.8 m ahead
    ep = make_episode(start=(1.2, 0.0, -1.5), goal=(5.3, 0.0, -1.0), scene_id=scene.scene_id)
    env = SimEnv(scene, ep, "r2r")
    env.reset()
    ids, counts = np.unique(env.truth_frame().instance_ids, return_counts=True)
    assert 2 in ids.tolist() and counts[ids.tolist().index(2)] > 100


def test_mpcat40_names_on_request(scan_root):
    s = load_mp3d_scene(scan_root / "mp3d" / SCAN / f"{SCAN}_semantic.ply", config=Mp3dConfig(category="mpcat40"))
    # mpcat40: sofa -> couch, counter -> kitchen counter, chest_of_drawers -> dresser
    assert {i: o.category for i, o in s.objects.items()} == {2: "couch", 3: "bed", 4: "kitchen counter", 5: "dresser"}


def test_house_parser_reads_every_record(tmp_path):
    p = tmp_path / "x.house"
    p.write_text(house_text("x"))
    house = read_house(p)
    assert house.name == "x" and sorted(house.objects) == [o[0] for o in OBJECTS] and sorted(house.regions) == [0, 1]
    assert house.categories[4] == ("kitchen counter", "counter") and house.regions[1].code == "b"


# ---- bad input: one SceneError naming the file --------------------------------------------------

def _broken(tmp_path, edit) -> tuple:
    d = write_mp3d_scan(tmp_path, SCAN, glb=False)
    house = d / f"{SCAN}.house"
    house.write_text(edit(house.read_text()))
    return d / f"{SCAN}_semantic.ply", house


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace("ASCII 1.1", "ASCII 2.0"), "not an MP3D .house file"),
    (lambda t: t.replace("O 2 0 2 1.200000", "O 2 0 2 one"), "expected 12 numbers"),
    (lambda t: "\n".join(ln if not ln.startswith("O 3") else ln[:20] for ln in t.splitlines()), "fields, expected at least 16"),
    (lambda t: t.replace("O 2 0 2 ", "O 2 0 9 "), "category 9, which no C record defines"),
    (lambda t: t.replace("O 5 1 5 ", "O 5 7 5 "), "region 7, which no R record defines"),
    (lambda t: t.replace("O 4 0 4 ", "O 3 0 4 "), "object index 3 is negative or repeated"),
])
def test_corrupt_house_is_one_line_naming_it(tmp_path, edit, words):
    ply, house = _broken(tmp_path, edit)
    with pytest.raises(SceneError) as info:
        load_scene(ply)
    msg = info.value.format()
    assert str(house) in msg and words in msg and "\n" not in msg


def test_missing_house_names_the_expected_file(tmp_path):
    d = write_mp3d_scan(tmp_path / "mp3d", SCAN)
    (d / f"{SCAN}.house").unlink()
    with pytest.raises(SceneError) as info:
        open_scene(f"mp3d/{SCAN}/{SCAN}.glb", tmp_path)
    assert str(d / f"{SCAN}.house") in info.value.format() and "missing" in info.value.format()


def test_house_of_another_scan_is_refused(tmp_path):
    ply, house = _broken(tmp_path, lambda t: "\n".join(ln for ln in t.splitlines() if not ln.startswith(("O 4", "O 5"))))
    with pytest.raises(SceneError, match=r"face object id 4 is not an object of synthScan01.house \(2 ids of the mesh"):
        load_scene(ply)


def test_semantic_ply_without_ids_is_refused(tmp_path):
    import trimesh

    d = tmp_path / SCAN
    d.mkdir()
    trimesh.creation.box().export(d / f"{SCAN}_semantic.ply")
    (d / f"{SCAN}.house").write_text(house_text(SCAN))
    with pytest.raises(SceneError, match="no object_id property"):
        load_scene(d / f"{SCAN}_semantic.ply")


def test_plain_mp3d_glb_without_annotations_reads_z_up(tmp_path):
    d = write_mp3d_scan(tmp_path / "mp3d", SCAN)
    (d / f"{SCAN}_semantic.ply").unlink()
    s = open_scene(f"mp3d/{SCAN}/{SCAN}.glb", tmp_path)
    assert not s.labelled and s.source.endswith(".glb")
    assert s.bounds[1][1] == pytest.approx(ROOM[2], abs=1e-5)  # height along y: z-up was turned
