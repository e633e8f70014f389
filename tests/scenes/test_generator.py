"""The procedural generator: determinism, categories, look-alikes, walls, doors."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from evaltool.scenes.export import scene_to_glb_bytes
from evaltool.scenes.generator import generate_apartment, generate_scene
from evaltool.scenes.generator.catalogue import CATALOGUE, LOOKALIKE_PAIRS, ROOM_FURNITURE, color_name
from evaltool.scenes.scene import NO_OBJECT


def _mesh_hash(scene) -> str:
    h = hashlib.sha256()
    for a in (scene.vertices, scene.faces, scene.face_object_ids, scene.vertex_colors):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def batch():
    return [generate_apartment(seed) for seed in range(12)]


def test_same_seed_same_bytes_other_seed_differs():
    a, b, c = generate_scene(42), generate_scene(42), generate_scene(43)
    assert _mesh_hash(a) == _mesh_hash(b)
    assert scene_to_glb_bytes(a) == scene_to_glb_bytes(b)
    assert _mesh_hash(a) != _mesh_hash(c)


def test_room_counts_and_types(batch):
    counts = {len(a.layout.rooms) for a in batch}
    assert counts <= set(range(3, 8)) and len(counts) >= 3
    types = {r.type for a in batch for r in a.layout.rooms}
    assert types == set(ROOM_FURNITURE)


def test_at_least_25_categories_and_several_instances(batch):
    cats = [o.category for a in batch for o in a.scene.objects.values()]
    assert len(CATALOGUE) >= 25
    assert len(set(cats)) >= 25
    per_scene_max = max(max(np.unique([o.category for o in a.scene.objects.values()], return_counts=True)[1]) for a in batch)
    assert per_scene_max >= 3  # e.g. chairs round a table, paintings, plants


def test_lookalike_pairs_present(batch):
    cats = {o.category for a in batch for o in a.scene.objects.values()}
    for pair in (("couch", "armchair"), ("dining table", "desk"), ("shelf", "cabinet")):
        assert pair in LOOKALIKE_PAIRS
        assert set(pair) <= cats
    together = sum({"couch", "armchair"} <= {o.category for o in a.scene.objects.values()} for a in batch)
    assert together >= 6


def test_walls_are_0_1_thick_and_2_5_high(batch):
    for a in batch:
        walls = [b for b in a.structure if b.kind == "wall"]
        assert walls
        for w in walls:
            du, dv = w.rect[2] - w.rect[0], w.rect[3] - w.rect[1]
            assert min(du, dv) == pytest.approx(0.1, abs=1e-9)
            assert (w.y0, w.y1) == (0.0, 2.5)
        # the mesh agrees: structure spans 0..2.5 m above the floor (plus floor/ceiling slabs)
        ys = a.scene.vertices[a.scene.faces[a.scene.face_object_ids == NO_OBJECT].ravel(), 1]
        assert ys.min() == pytest.approx(-0.05) and ys.max() == pytest.approx(2.55)


def test_door_openings_0_9_to_1_2_m_and_open_in_the_mesh(batch):
    for a in batch:
        assert len(a.layout.doors) >= len(a.layout.rooms) - 1  # a spanning tree at least
        s = a.scene
        struct = s.faces[s.face_object_ids == NO_OBJECT]
        tri = s.vertices[struct]
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        for d in a.layout.doors:
            assert 0.9 - 1e-9 <= d.width <= 1.2 + 1e-9
            # the opening volume (door line +-0.04 m, 0.01 m inside the jambs, up to 2.0 m) holds no wall triangle
            if d.axis == "u":  # wall u = coord: Habitat z = -u, opening along v: x = -v
                box_lo = np.array([-d.hi + 0.01, 0.01, -d.coord - 0.04])
                box_hi = np.array([-d.lo - 0.01, 2.0, -d.coord + 0.04])
            else:
                box_lo = np.array([-d.coord - 0.04, 0.01, -d.hi + 0.01])
                box_hi = np.array([-d.coord + 0.04, 2.0, -d.lo - 0.01])
            inside = np.all((hi > box_lo) & (lo < box_hi), axis=1)
            assert not inside.any(), f"seed {a.seed}: door {d} blocked"


def test_objects_have_colours_rooms_and_realistic_sizes(batch):
    for a in batch:
        for p, (oid, o) in zip(a.furniture, sorted(a.scene.objects.items()), strict=True):
            spec = CATALOGUE[o.category]
            w, d, h = p.size
            assert spec.width[0] - 1e-9 <= w <= spec.width[1] + 1e-9 or spec.placement.startswith("on:")
            assert spec.height[0] - 1e-9 <= h <= spec.height[1] + 1e-9
            assert o.room in a.scene.rooms
            assert color_name(o.color) in spec.colors
            faces = a.scene.faces[a.scene.face_object_ids == oid]
            assert len(faces)
            pts = a.scene.vertices[faces.ravel()]
            local = (pts - o.center) @ o.rotation  # the oriented box holds every vertex of the object
            assert np.all(np.abs(local) <= o.extents / 2 + 1e-6)
