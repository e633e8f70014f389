"""Small scenes and episodes for the simulator tests, built from trimesh boxes (Habitat frame, y up)."""

from __future__ import annotations

import numpy as np
import trimesh

from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.pose import heading_to_quaternion
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject


def box(center, extents) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(center))


def scene_from_parts(parts, scene_id="test/box", floor_heights=(0.0,), colors=None) -> Scene:
    """``parts``: list of ``(mesh, object_id, category)``; object_id -1 is structure."""
    vertices, faces, ids, objects = [], [], [], {}
    offset = 0
    for mesh, oid, category in parts:
        vertices.append(np.asarray(mesh.vertices, dtype=float))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        ids.append(np.full(len(mesh.faces), oid, dtype=np.int32))
        offset += len(mesh.vertices)
        if oid != NO_OBJECT:
            lo, hi = mesh.bounds
            color = np.array((colors or {}).get(oid, (40 * oid % 256, 100, 200)), dtype=np.uint8)
            objects[oid] = SceneObject(oid, category, (lo + hi) / 2, hi - lo, color=color)
    return Scene(
        scene_id=scene_id,
        vertices=np.concatenate(vertices),
        faces=np.concatenate(faces),
        face_object_ids=np.concatenate(ids),
        objects=objects,
        floor_heights=tuple(floor_heights),
    )


def room_parts(size_x=6.0, size_z=8.0, height=2.5, thickness=0.1):
    """A closed box room: floor slab top at y=0, walls around x in [-sx/2, sx/2], z in [-sz/2, sz/2]."""
    hx, hz, t = size_x / 2, size_z / 2, thickness
    return [
        (box([0, -t / 2, 0], [size_x + 2 * t, t, size_z + 2 * t]), NO_OBJECT, "floor"),
        (box([0, height + t / 2, 0], [size_x + 2 * t, t, size_z + 2 * t]), NO_OBJECT, "ceiling"),
        (box([-hx - t / 2, height / 2, 0], [t, height, size_z]), NO_OBJECT, "wall"),
        (box([hx + t / 2, height / 2, 0], [t, height, size_z]), NO_OBJECT, "wall"),
        (box([0, height / 2, -hz - t / 2], [size_x, height, t]), NO_OBJECT, "wall"),
        (box([0, height / 2, hz + t / 2], [size_x, height, t]), NO_OBJECT, "wall"),
    ]


def box_room(**kwargs) -> Scene:
    return scene_from_parts(room_parts(**kwargs))


def episode(start, goal, heading=0.0, scene_id="test/box", episode_id="1") -> Episode:
    goal = np.asarray(goal, dtype=float)
    return Episode(
        episode_id=episode_id,
        scene_id=scene_id,
        start_position=np.asarray(start, dtype=float),
        start_rotation=heading_to_quaternion(heading),
        goals=(Goal(goal, 3.0),),
        instruction=Instruction("go"),
        reference_path=np.stack([np.asarray(start, dtype=float), goal]),
    )


def load_van_gogh(shared_data) -> Scene:
    """The real van-gogh room mesh through the scenes loader (a z-up PLY; floor level estimated)."""
    from evaltool.scenes.loaders import load_scene

    return load_scene(shared_data / "meshes" / "van-gogh-room.mesh.ply", scene_id="van-gogh-room")
