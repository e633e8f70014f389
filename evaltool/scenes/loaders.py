"""Load GLB/GLTF, PLY and OBJ scene meshes into a :class:`Scene` (Habitat frame); the format readers
(trimesh) are :mod:`evaltool.scenes.meshfiles`.

Where the labels come from, in order:
- PLY: a face property ``object_id`` (also ``objectId``/``instance_id``), read from
  ``metadata["_ply_raw"]`` because trimesh does not put it back into ``face_attributes``; else the
  same property per vertex (a face takes the id its vertices share).
- GLB/GLTF/OBJ: one node (OBJ: one ``o`` object) per object, labelled by the node's ``extras``
  ``{"object_id", "category"}`` (what :mod:`evaltool.scenes.export` writes) or by a node name
  ``obj_<id>_<category>``.
- A JSON sidecar ``<scene>.objects.json`` (:mod:`evaltool.scenes.sidecar`) gives categories and
  boxes; a mesh without per-face ids but with sidecar boxes gets its faces labelled by box.
A mesh with none of these loads as geometry only. A real scan (MP3D ``_semantic.ply`` + ``.house``,
HM3D ``.semantic.glb`` + ``.semantic.txt``) goes to :mod:`evaltool.scenes.real` instead.

Up axis: glTF is y-up by its specification; PLY scans (MP3D, Replica, ScanNet) are usually z-up;
OBJ exporters default to y-up. ``LoadConfig.up_axis`` (or the sidecar's ``up_axis``) overrides the
format default. A z-up file is turned into the Habitat frame as Habitat does for MP3D:
``(x, y, z) -> (x, z, -y)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaltool.errors import SceneError
from evaltool.scenes.floor import FloorConfig, estimate_floor_heights
from evaltool.scenes.labels import face_boxes, faces_in_boxes
from evaltool.scenes.meshfiles import DEFAULT_UP_AXIS, MESH_READERS, z_up_to_habitat
from evaltool.scenes.real import load_real_scene, semantic_files
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject
from evaltool.scenes.sidecar import find_sidecar, read_sidecar
from evaltool.scenes.validate import check_mesh

#: category given to labelled faces whose id no sidecar names
UNNAMED_CATEGORY = "object"


@dataclass(frozen=True)
class LoadConfig:
    """How a mesh file becomes a Scene.

    Attributes:
        up_axis: ``"y"`` or ``"z"``: the file's up axis; ``None`` = the sidecar's, else the format's
            default (glb/gltf/obj ``y``, ply ``z``).
        max_degenerate_fraction: share of zero-area triangles (0-1) dropped silently; more is an error.
        use_sidecar: read ``<scene>.objects.json`` next to the file when present.
        floor: floor-height estimation (used when no sidecar gives the heights).
        semantic: load a real scan's annotations instead of its plain mesh when they lie beside it
            (MP3D ``<scan>_semantic.ply`` + ``.house``, HM3D ``<id>.semantic.glb`` + ``.semantic.txt``;
            :mod:`evaltool.scenes.real`).
    """

    up_axis: str | None = None
    max_degenerate_fraction: float = 0.01
    use_sidecar: bool = True
    floor: FloorConfig = field(default_factory=FloorConfig)
    semantic: bool = True


def load_scene(path: str | Path, *, scene_id: str | None = None, config: LoadConfig = LoadConfig()) -> Scene:
    """Read a mesh file (and its sidecar) into a Scene in the Habitat frame.

    Raises:
        SceneError: unreadable file, unknown format, NaN/degenerate triangles, no floor; the message
            names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError("scene file does not exist", path=path)
    if config.semantic:
        if (found := semantic_files(path)) is not None:
            return load_real_scene(*found, scene_id=scene_id)
    suffix = path.suffix.lower()
    if suffix not in MESH_READERS:
        raise SceneError(f"unknown scene format {suffix!r}; readable: {', '.join(MESH_READERS.names())}", path=path)
    raw = MESH_READERS.get(suffix)(path)
    side = read_sidecar(sc) if config.use_sidecar and (sc := find_sidecar(path)) else None

    up = config.up_axis or (side or {}).get("up_axis") or DEFAULT_UP_AXIS[suffix]
    if up not in ("y", "z"):
        raise SceneError(f"up axis must be 'y' or 'z', got {up!r}", path=path)
    check_vertices = raw.vertices
    keep = check_mesh(check_vertices, raw.faces, path=path, max_degenerate_fraction=config.max_degenerate_fraction)
    vertices = z_up_to_habitat(raw.vertices) if up == "z" else np.asarray(raw.vertices, dtype=float)
    faces = raw.faces[keep]
    face_ids = None if raw.face_ids is None else raw.face_ids[keep]

    categories = dict(raw.categories)
    side_objects: dict[int, SceneObject] = {}
    if side:
        side_objects = side["objects"]
        categories.update({oid: o.category for oid, o in side_objects.items()})
        if face_ids is None and side_objects:
            boxed = {oid: o for oid, o in side_objects.items() if oid not in side["boxless"]}
            face_ids = faces_in_boxes(vertices, faces, boxed)
    if face_ids is None:
        face_ids = np.full(len(faces), NO_OBJECT, dtype=np.int32)

    objects: dict[int, SceneObject] = {}
    for oid, (center, extents) in face_boxes(vertices, faces, face_ids).items():
        so = side_objects.get(oid)
        if so is not None and oid not in side["boxless"]:
            objects[oid] = so
        else:
            kw = {"color": so.color, "room": so.room} if so is not None else {}
            objects[oid] = SceneObject(oid, categories.get(oid, UNNAMED_CATEGORY), center, extents, **kw)
    for oid, so in side_objects.items():  # objects the sidecar boxes but no face carries
        if oid not in objects and oid not in side["boxless"]:
            objects[oid] = so

    floors = (side or {}).get("floor_heights") or estimate_floor_heights(vertices, faces, config=config.floor, path=path)
    return Scene(
        scene_id=scene_id or (side or {}).get("scene_id") or path.name,
        vertices=vertices,
        faces=faces,
        face_object_ids=face_ids.astype(np.int32),
        objects=dict(sorted(objects.items())),
        floor_heights=tuple(floors),
        vertex_colors=raw.vertex_colors,
        source=str(path),
        rooms=(side or {}).get("rooms") or {},
    )
