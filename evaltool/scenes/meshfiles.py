"""The scene mesh formats' readers (PLY, GLB/GLTF, OBJ through trimesh), by file suffix, each returning
a :class:`RawMesh` in the file's own frame, and the z-up -> Habitat turn. :mod:`evaltool.scenes.loaders`
makes a Scene of what they read; the real scans' loaders (MP3D, HM3D) read their meshes here too."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaltool.errors import SceneError
from evaltool.registry import Registry
from evaltool.scenes.scene import NO_OBJECT
from evaltool.scenes.semantic import face_ids_from_vertex_ids

PLY_ID_FIELDS = ("object_id", "objectId", "instance_id")
_NODE_NAME = re.compile(r"^obj_(\d+)_(.+)$")


@dataclass
class RawMesh:
    """What a format reader returns, in the file's own frame."""

    vertices: np.ndarray
    faces: np.ndarray
    face_ids: np.ndarray | None = None
    vertex_colors: np.ndarray | None = None
    categories: dict[int, str] = field(default_factory=dict)
    #: (V,) per-vertex object ids where the file has them (PLY vertex property ``object_id``)
    vertex_ids: np.ndarray | None = None


MeshReader = Callable[[Path], RawMesh]
#: readers by lower-case file suffix
MESH_READERS: Registry[MeshReader] = Registry("scene mesh reader")
DEFAULT_UP_AXIS = {".glb": "y", ".gltf": "y", ".obj": "y", ".ply": "z"}


def _trimesh():
    import trimesh

    return trimesh


def _vertex_colors(mesh) -> np.ndarray | None:
    try:
        vis = mesh.visual
        if vis.kind == "texture":
            material = vis.material
            image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
            if image is None or vis.uv is None:
                return None  # UVs without an image: no colour to sample
            vis = vis.to_color()
        if vis.kind in ("vertex", "face"):
            return np.asarray(vis.vertex_colors, dtype=np.uint8)[:, :3].copy()
    except Exception:  # noqa: BLE001 - a texture trimesh cannot sample leaves the mesh uncoloured
        return None
    return None


@MESH_READERS.register(".ply")
def read_ply(path: Path) -> RawMesh:
    trimesh = _trimesh()
    try:
        m = trimesh.load(str(path), process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for a broken file
        raise SceneError(f"cannot read PLY mesh: {exc}", path=path) from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise SceneError(f"PLY file holds no triangles (loaded {type(m).__name__})", path=path)
    ply_raw = (m.metadata or {}).get("_ply_raw", {})
    face_ids = _ply_property(ply_raw, "face")
    vertex_ids = _ply_property(ply_raw, "vertex")
    if vertex_ids is not None and len(vertex_ids) != len(m.vertices):
        raise SceneError(f"PLY vertex property has {len(vertex_ids)} values for {len(m.vertices)} vertices", path=path)
    if face_ids is not None and len(face_ids) != len(m.faces):
        raise SceneError(f"PLY face property has {len(face_ids)} values for {len(m.faces)} faces", path=path)
    if vertex_ids is not None:
        vertex_ids = np.where(vertex_ids < 0, NO_OBJECT, vertex_ids).astype(np.int32)
        if face_ids is None:  # per-vertex ids (newer habitat semantic PLYs): a face takes its vertices' id
            face_ids = face_ids_from_vertex_ids(m.faces, vertex_ids)
    if face_ids is not None:
        face_ids = np.where(face_ids < 0, NO_OBJECT, face_ids).astype(np.int32)
    return RawMesh(
        vertices=np.asarray(m.vertices, dtype=float),
        faces=np.asarray(m.faces, dtype=np.int64),
        face_ids=face_ids,
        vertex_colors=_vertex_colors(m),
        vertex_ids=vertex_ids,
    )


def _ply_property(ply_raw: dict, element: str) -> np.ndarray | None:
    """The first of :data:`PLY_ID_FIELDS` on a PLY element (``face`` or ``vertex``), as int32."""
    raw = ply_raw.get(element, {}).get("data")
    if raw is None or not raw.dtype.names:
        return None
    for name in PLY_ID_FIELDS:
        if name in raw.dtype.names:
            return np.asarray(raw[name]).reshape(-1).astype(np.int32)
    return None


def _node_label(name: str, extras: dict) -> tuple[int, str | None] | None:
    if isinstance(extras, dict) and isinstance(extras.get("object_id"), int):
        return int(extras["object_id"]), extras.get("category")
    match = _NODE_NAME.match(name)
    if match:
        return int(match.group(1)), match.group(2)
    return None


def read_scene_graph(path: Path) -> RawMesh:
    """GLB/GLTF/OBJ: every mesh node in world coordinates, concatenated; labels from nodes."""
    trimesh = _trimesh()
    kwargs = {"split_object": True, "group_material": False} if path.suffix.lower() == ".obj" else {}
    try:
        scene = trimesh.load(str(path), force="scene", process=False, **kwargs)
    except Exception as exc:  # noqa: BLE001
        raise SceneError(f"cannot read mesh: {exc}", path=path) from None
    verts, faces, ids, colors, cats = [], [], [], [], {}
    any_label = any_color = False
    offset = 0
    edge_data = scene.graph.transforms.edge_data
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        mesh = scene.geometry.get(geom_name)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        extras = {}
        for (_, child), data in edge_data.items():
            if child == node:
                extras = data.get("metadata") or {}
        label = _node_label(str(node), extras) or _node_label(str(geom_name), mesh.metadata.get("extras") or {})
        v = np.asarray(mesh.vertices, dtype=float) @ transform[:3, :3].T + transform[:3, 3]
        verts.append(v)
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        oid = NO_OBJECT if label is None or label[0] < 0 else label[0]
        ids.append(np.full(len(mesh.faces), oid, dtype=np.int32))
        if label is not None and label[0] >= 0:
            any_label = True
            if label[1]:
                cats[label[0]] = str(label[1])
        c = _vertex_colors(mesh)
        any_color |= c is not None
        colors.append(c if c is not None else np.full((len(v), 3), 180, dtype=np.uint8))
        offset += len(v)
    if not faces:
        raise SceneError("file holds no triangle meshes", path=path)
    return RawMesh(
        vertices=np.concatenate(verts),
        faces=np.concatenate(faces),
        face_ids=np.concatenate(ids) if any_label else None,
        vertex_colors=np.concatenate(colors) if any_color else None,
        categories=cats,
    )


for _suffix in (".glb", ".gltf", ".obj"):
    MESH_READERS.add(_suffix, read_scene_graph)


def z_up_to_habitat(points: np.ndarray) -> np.ndarray:
    """(..., 3) points of a z-up file -> Habitat (y up): ``(x, y, z) -> (x, z, -y)`` (habitat's
    ``quatf::FromTwoVectors(-Z, gravity)``, a -90 deg turn about X)."""
    p = np.asarray(points, dtype=float)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)
