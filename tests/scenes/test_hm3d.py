"""HM3D-Semantics scans (.semantic.glb + .semantic.txt) load into the labelled Scene model."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.errors import SceneError
from evaltool.scenes.hm3d import load_hm3d_scene, read_semantic_txt
from evaltool.scenes.loaders import load_scene
from evaltool.scenes.resolve import open_scene
from evaltool.scenes.scene import NO_OBJECT
from tests.scenes.scans import ROOM, expected_center, write_hm3d_scan

SCAN = "AbCdEfGhIjK"


@pytest.fixture(scope="module")
def scan_dir(tmp_path_factory):
    return write_hm3d_scan(tmp_path_factory.mktemp("hm3d"), SCAN)


@pytest.fixture(scope="module")
def scene(scan_dir):
    return load_scene(scan_dir / f"{SCAN}.semantic.glb")


def test_categories_ids_and_centres(scene):
    # instance id = index + 1 in the .txt; wall (1) and floor (2) are structure
    assert {i: o.category for i, o in scene.objects.items()} == {3: "couch", 4: "bed", 5: "kitchen counter", 6: "nightstand"}
    assert set(np.unique(scene.face_object_ids).tolist()) == {NO_OBJECT, 3, 4, 5, 6}
    for iid in (3, 5, 6):  # axis-aligned boxes: the centre of an unrotated box is its .house-free centre
        np.testing.assert_allclose(scene.objects[iid].center, expected_center(iid - 1), atol=1e-5)
    np.testing.assert_allclose(scene.objects[3].extents, [1.8, 0.8, 0.8], atol=1e-5)  # Habitat axes (x, y, z)
    assert scene.floor_heights == pytest.approx((0.0,), abs=1e-6)
    assert scene.bounds[1][1] == pytest.approx(ROOM[2], abs=1e-5)  # z-up glb turned to y-up


def test_regions_are_rooms(scene):
    assert set(scene.rooms) == {"region 0", "region 1"}
    assert scene.objects[3].room == "region 0" and scene.objects[4].room == "region 1"
    # region 0 holds the couch and the counter: its plane box covers both
    box = scene.rooms["region 0"]
    for iid in (3, 5):
        c = scene.objects[iid].center
        assert box[0][0] <= -c[2] <= box[1][0] and box[0][1] <= -c[0] <= box[1][1]


def test_open_scene_finds_the_semantic_glb_beside_the_basis_glb(tmp_path):
    d = write_hm3d_scan(tmp_path, SCAN, folder=f"hm3d/val/00800-{SCAN}")
    s = open_scene(f"hm3d/val/00800-{SCAN}/{SCAN}.basis.glb", tmp_path)  # no basis.glb: the semantic one stands in
    assert s.source.endswith(".semantic.glb") and 3 in s.objects
    (d / f"{SCAN}.basis.glb").write_bytes((d / f"{SCAN}.semantic.glb").read_bytes())
    s = open_scene(f"hm3d/val/00800-{SCAN}/{SCAN}.basis.glb", tmp_path)
    assert s.source.endswith(".semantic.glb") and 3 in s.objects


def test_colours_the_txt_does_not_list_are_structure(tmp_path):
    d = write_hm3d_scan(tmp_path, SCAN)
    txt = d / f"{SCAN}.semantic.txt"
    txt.write_text("\n".join(ln for ln in txt.read_text().splitlines() if not ln.startswith("4,")) + "\n")
    s = load_hm3d_scene(d / f"{SCAN}.semantic.glb")
    assert 4 not in s.objects and 4 not in s.face_object_ids.tolist() and 3 in s.objects


def test_texture_painted_semantic_glb(tmp_path):
    """Semantic colours in a texture (HM3D's has_semantic_textures): each face reads its centroid's texel."""
    import trimesh
    from PIL import Image

    from tests.scenes.scans import _color, meshes_z_up

    parts = meshes_z_up()
    img = np.zeros((8, 8, 3), dtype=np.uint8)
    scene = trimesh.Scene()
    for k, (idx, mesh) in enumerate(parts):
        img[idx, :] = _color(idx)  # row idx holds object idx's colour
        v = 1.0 - (idx + 0.5) / 8  # trimesh UV: row = (1 - v) * (H - 1) -> nearest row idx
        uv = np.tile([0.5, v], (len(mesh.vertices), 1))
        m = mesh.copy()
        m.visual = trimesh.visual.TextureVisuals(uv=uv, image=None)
        scene.add_geometry(m, geom_name=f"p{k}")
    image = Image.fromarray(img)
    for g in scene.geometry.values():
        g.visual = trimesh.visual.TextureVisuals(uv=g.visual.uv, image=image)
    d = write_hm3d_scan(tmp_path, SCAN)
    scene.export(d / f"{SCAN}.semantic.glb")
    s = load_hm3d_scene(d / f"{SCAN}.semantic.glb")
    assert {i: o.category for i, o in s.objects.items()} == {3: "couch", 4: "bed", 5: "kitchen counter", 6: "nightstand"}
    assert (s.face_object_ids == 3).sum() == 12


@pytest.mark.parametrize("text, words", [
    ("HM3D Annotations\n1,FF0000,\"chair\",0\n", "not an HM3D .semantic.txt"),
    ("HM3D Semantic Annotations\n1,FF0000,\"chair\"\n", "expected 4 comma-separated fields"),
    ("HM3D Semantic Annotations\n1,FF00G0,\"chair\",0\n", "6 hex digits"),
    ("HM3D Semantic Annotations\nx,FF0000,\"chair\",0\n", "must be integers"),
    ("HM3D Semantic Annotations\n1,FF0000,\"chair\",0\n2,FF0000,\"bed\",0\n", "also instance 1"),
    ("HM3D Semantic Annotations\n1,FF0000,\"chair\",0\n1,00FF00,\"bed\",0\n", "negative or repeated"),
    ("HM3D Semantic Annotations\n", "lists no objects"),
])
def test_corrupt_txt_is_one_line_naming_it(tmp_path, text, words):
    p = tmp_path / "x.semantic.txt"
    p.write_text(text)
    with pytest.raises(SceneError) as info:
        read_semantic_txt(p)
    assert str(p) in info.value.format() and words in info.value.format() and "\n" not in info.value.format()


def test_missing_txt_names_it(tmp_path):
    d = write_hm3d_scan(tmp_path, SCAN)
    (d / f"{SCAN}.semantic.txt").unlink()
    with pytest.raises(SceneError, match=r"AbCdEfGhIjK\.semantic\.txt: HM3D \.semantic\.txt is missing"):
        load_scene(d / f"{SCAN}.semantic.glb")


def test_txt_of_another_scan_is_refused(tmp_path):
    d = write_hm3d_scan(tmp_path, SCAN)
    (d / f"{SCAN}.semantic.txt").write_text('HM3D Semantic Annotations\n1,010203,"chair",0\n')
    with pytest.raises(SceneError, match="no face colour of the mesh is listed"):
        load_scene(d / f"{SCAN}.semantic.glb")


def test_unreadable_glb_names_it(tmp_path):
    d = write_hm3d_scan(tmp_path, SCAN)
    (d / f"{SCAN}.semantic.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(SceneError, match="cannot read HM3D semantic mesh"):
        load_scene(d / f"{SCAN}.semantic.glb")
