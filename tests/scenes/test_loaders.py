"""Loaders, export round trip, sidecar, resolver and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from evaltool.errors import SceneError
from evaltool.scenes.export import export_scene
from evaltool.scenes.generator import generate_scene
from evaltool.scenes.loaders import load_scene
from evaltool.scenes.resolve import open_scene, resolve_scene_path
from evaltool.scenes.scene import NO_OBJECT
from evaltool.scenes.sidecar import sidecar_path


def _face_signature(scene):
    """(face centroid rounded, object id) rows, sorted: compares labelling independent of face order."""
    c = np.round(scene.vertices[scene.faces].mean(axis=1), 4)
    rows = np.concatenate([c, scene.face_object_ids[:, None].astype(float)], axis=1)
    return rows[np.lexsort(rows.T[::-1])]


def _floor_room(tmp_path, with_ids: bool):
    """A 4 x 3 m floor (y up in the file's z-up frame: floor at z = 0) plus a 1 m box 'table' (id 7)."""
    floor = trimesh.creation.box(extents=(4.0, 3.0, 0.1), transform=trimesh.transformations.translation_matrix((0, 0, -0.05)))
    table = trimesh.creation.box(extents=(1.0, 1.0, 0.75), transform=trimesh.transformations.translation_matrix((1, 0.5, 0.375)))
    mesh = trimesh.util.concatenate([floor, table])
    if with_ids:
        mesh.face_attributes["object_id"] = np.array([-1] * len(floor.faces) + [7] * len(table.faces), dtype=np.int32)
    path = tmp_path / "room.ply"
    mesh.export(path, file_type="ply", include_attributes=with_ids)
    return path, len(floor.faces), len(table.faces)


def test_glb_sidecar_round_trip_keeps_face_ids_and_categories(tmp_path):
    scene = generate_scene(5, scene_id="gen/test/scene_00005.glb")
    glb, side = export_scene(scene, tmp_path / "scene_00005.glb")
    assert side == sidecar_path(glb) and side.name == "scene_00005.objects.json"
    back = load_scene(glb)
    assert back.scene_id == "gen/test/scene_00005.glb"
    np.testing.assert_allclose(_face_signature(back), _face_signature(scene), atol=2e-4)
    assert {k: o.category for k, o in back.objects.items()} == {k: o.category for k, o in scene.objects.items()}
    for k, o in scene.objects.items():
        np.testing.assert_allclose(back.objects[k].center, o.center, atol=1e-6)
        assert back.objects[k].room == o.room
    assert back.floor_heights == (0.0,) and set(back.rooms) == set(scene.rooms)
    # labels come from the GLB nodes alone too (no sidecar)
    side.unlink()
    bare = load_scene(glb)
    assert {k: o.category for k, o in bare.objects.items()} == {k: o.category for k, o in scene.objects.items()}
    assert bare.floor_heights[0] == pytest.approx(0.0, abs=0.03)  # estimated from the floor slabs


def test_ply_object_id_face_property_loads_labelled(tmp_path):
    path, n_floor, n_table = _floor_room(tmp_path, with_ids=True)
    s = load_scene(path)  # PLY default up axis: z
    assert s.labelled and set(s.objects) == {7}
    assert (s.face_object_ids == 7).sum() == n_table and (s.face_object_ids == NO_OBJECT).sum() == n_floor
    assert s.objects[7].category == "object"
    # z-up (x, y, z) -> Habitat (x, z, -y): the table's centre (1, 0.5, 0.375) lands at (1, 0.375, -0.5)
    np.testing.assert_allclose(s.objects[7].center, [1.0, 0.375, -0.5], atol=1e-6)
    np.testing.assert_allclose(s.objects[7].extents, [1.0, 0.75, 1.0], atol=1e-6)
    assert s.floor_heights == pytest.approx((0.0,), abs=1e-6)


def test_sidecar_names_categories_and_labels_an_unlabelled_mesh(tmp_path):
    path, _, n_table = _floor_room(tmp_path, with_ids=False)
    unlabelled = load_scene(path)
    assert not unlabelled.labelled and (unlabelled.face_object_ids == NO_OBJECT).all()
    sidecar_path(path).write_text(json.dumps({"objects": [
        {"object_id": 3, "category": "dining table", "center": [1.0, 0.375, -0.5], "extents": [1.02, 0.77, 1.02]}]}))
    s = load_scene(path)
    assert s.objects[3].category == "dining table" and (s.face_object_ids == 3).sum() == n_table


def test_van_gogh_room_loads_unlabelled_with_floor_estimated(shared_data):
    s = load_scene(shared_data / "meshes" / "van-gogh-room.mesh.ply")
    assert len(s.faces) == 11272 and not s.labelled
    assert len(s.floor_heights) == 1 and abs(s.floor_heights[0]) < 0.05  # floor at z ~ 0 in the z-up file
    extent = s.bounds[1] - s.bounds[0]
    np.testing.assert_allclose(extent, [6.77, 3.86, 3.54], atol=0.02)  # 3.9 m is the height once y is up


def test_van_gogh_room_yields_a_navigable_map(shared_data):
    from evaltool.sim.navigable import compute_navigable_map

    s = load_scene(shared_data / "meshes" / "van-gogh-room.mesh.ply")
    nav = compute_navigable_map(s, 0.1, 1.5)
    assert nav.grid.any() and 3.0 < nav.area < 6.8 * 3.5


def test_no_floor_mesh_raises_naming_the_file(tmp_path):
    wall = trimesh.creation.box(extents=(4.0, 2.5, 0.1))  # y-up glTF: a vertical slab, 0.4 m^2 facing up
    path = tmp_path / "wall.glb"
    wall.export(path)
    with pytest.raises(SceneError, match="no floor") as err:
        load_scene(path)
    assert str(path) in str(err.value)


def test_nan_and_degenerate_meshes_raise(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [np.nan, 0, 0]], dtype=float)
    path = tmp_path / "nan.ply"
    trimesh.Trimesh(v, [[0, 1, 2], [1, 2, 3]], process=False).export(path)
    with pytest.raises(SceneError, match="NaN") as err:
        load_scene(path)
    assert "nan.ply" in str(err.value)
    flat = tmp_path / "flat.obj"
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]] * 4, process=False).export(flat)
    with pytest.raises(SceneError, match="degenerate"):
        load_scene(flat)


def test_resolver_handles_mp3d_and_generated_layouts(tmp_path):
    scene = generate_scene(1, scene_id="gen/bench/scene_00001.glb")
    export_scene(scene, tmp_path / "build" / "bench" / "scenes" / "scene_00001.glb")
    mp3d = tmp_path / "scenes" / "mp3d" / "abc" / "abc.glb"
    export_scene(scene, mp3d)
    assert resolve_scene_path("gen/bench/scene_00001.glb", tmp_path / "build").name == "scene_00001.glb"
    assert resolve_scene_path("gen/bench/scene_00001.glb", tmp_path / "build" / "bench" / "scenes").is_file()
    assert resolve_scene_path("mp3d/abc/abc.glb", tmp_path / "scenes") == mp3d
    assert resolve_scene_path("mp3d/abc/abc.glb", tmp_path / "scenes" / "mp3d") == mp3d
    assert open_scene("mp3d/abc/abc.glb", [tmp_path / "nowhere", tmp_path / "scenes"]).scene_id == "mp3d/abc/abc.glb"
    with pytest.raises(SceneError, match="unknown scene id") as err:
        resolve_scene_path("mp3d/zzz/zzz.glb", tmp_path / "scenes")
    assert "zzz" in str(err.value)
