"""HM3D-Semantics scans: ``<id>.semantic.glb`` + ``<id>.semantic.txt`` -> a Scene.

Files (habitat-sim's ``HM3DSemanticScene`` and ``GenericSemanticMeshData``):

- ``<id>.semantic.txt``: first line ``HM3D Semantic Annotations``, then one object per line:
  ``instance_id,RRGGBB,"category",region_id`` (colour in hex). The instance id is the id habitat's
  semantic sensor shows; the region is a number (HM3D names no room types).
- ``<id>.semantic.glb``: the scan painted with one flat colour per object, as vertex colours or as a
  texture (``has_semantic_textures``). A face's colour is its vertices' shared colour, or the
  texel at its centroid's UV; colours the ``.txt`` does not list are structure (habitat gives them
  fresh ids of no category).

Transform: habitat loads a ``.glb`` stage with up ``(0, 0, 1)`` and front ``(0, 1, 0)`` unless a
dataset config says otherwise (``StageAttributesManager``: "assumes MP3D glb with gravity = -Z");
so vertices turn ``(x, y, z) -> (x, z, -y)`` as for MP3D. Object boxes are the axis-aligned boxes
of their faces in the Habitat frame (the ``.txt`` has no boxes).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaltool.errors import SceneError
from evaltool.scenes.categories import canonical_category, is_structure
from evaltool.scenes.floor import FloorConfig
from evaltool.scenes.labels import face_boxes
from evaltool.scenes.meshfiles import z_up_to_habitat
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject
from evaltool.scenes.semantic import assemble_scene, face_ids_from_vertex_ids, plane_box, require_file

TXT_HEADER = "HM3D Semantic Annotations"
SEMANTIC_GLB_SUFFIX = ".semantic.glb"


@dataclass(frozen=True)
class Hm3dConfig:
    """How an HM3D-Semantics scan becomes a Scene.

    Attributes:
        up_axis: the ``.semantic.glb``'s up axis (``z``: habitat's default for a glb stage; ``y``
            for a file exported y-up).
        max_degenerate_fraction: share of zero-area triangles (0-1) dropped silently; more is an error.
            Looser than for exported meshes (0.01): scans carry slivers, and a zero-area face changes
            no ray cast.
        floor: floor-height estimation.
    """

    up_axis: str = "z"
    max_degenerate_fraction: float = 0.05
    floor: FloorConfig = field(default_factory=FloorConfig)


@dataclass(frozen=True)
class Hm3dObject:
    instance_id: int
    color: tuple[int, int, int]
    category: str
    region: int


def read_semantic_txt(path: str | Path) -> dict[int, Hm3dObject]:
    """Instance id -> object of an HM3D ``.semantic.txt``.

    Raises:
        SceneError: unreadable file, wrong header, a line without four fields, a bad id, colour or
            region, or a repeated id or colour (naming the file and line).
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read HM3D .semantic.txt: {exc}", path=path) from None
    if not lines or lines[0].strip() != TXT_HEADER:
        first = lines[0][:40] if lines else ""
        raise SceneError(f"not an HM3D .semantic.txt: first line is {first!r}, expected {TXT_HEADER!r}", path=path)
    out: dict[int, Hm3dObject] = {}
    colors: dict[tuple[int, int, int], int] = {}
    for n, row in enumerate(csv.reader(lines[1:]), start=2):
        if not row or not "".join(row).strip():
            continue
        record = f"line {n}"
        if len(row) != 4:
            raise SceneError(f"expected 4 comma-separated fields (id,RRGGBB,\"category\",region), got {len(row)}",
                             path=path, record=record)
        try:
            iid, region = int(row[0]), int(row[3])
        except ValueError:
            raise SceneError(f"instance id and region must be integers, got {row[0]!r} and {row[3]!r}", path=path,
                             record=record) from None
        hexcol = row[1].strip()
        if len(hexcol) != 6 or any(c not in "0123456789abcdefABCDEF" for c in hexcol):
            raise SceneError(f"colour must be 6 hex digits RRGGBB, got {hexcol!r}", path=path, record=record)
        rgb = (int(hexcol[0:2], 16), int(hexcol[2:4], 16), int(hexcol[4:6], 16))
        if iid < 0 or iid in out:
            raise SceneError(f"instance id {iid} is negative or repeated", path=path, record=record)
        if rgb in colors:
            raise SceneError(f"colour {hexcol} is also instance {colors[rgb]}'s", path=path, record=record)
        colors[rgb] = iid
        out[iid] = Hm3dObject(iid, rgb, row[2].strip().strip('"'), region)
    if not out:
        raise SceneError("the file lists no objects", path=path)
    return out


def txt_path_of(glb_path: str | Path) -> Path:
    """``dir/<id>.semantic.glb`` -> ``dir/<id>.semantic.txt``."""
    p = Path(glb_path)
    base = p.name[: -len(SEMANTIC_GLB_SUFFIX)] if p.name.endswith(SEMANTIC_GLB_SUFFIX) else p.name.split(".", 1)[0]
    return p.with_name(f"{base}.semantic.txt")


def _pack(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.int64)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def _texture_face_colors(mesh, faces: np.ndarray) -> np.ndarray | None:
    """(F, 3) texel colour at each face's centroid UV (trimesh's UV convention), or None."""
    vis = mesh.visual
    material = getattr(vis, "material", None)
    image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
    if image is None or getattr(vis, "uv", None) is None:
        return None
    img = np.asarray(image.convert("RGB"))
    h, w = img.shape[:2]
    uv = np.asarray(vis.uv, dtype=float)[faces].mean(axis=1)
    cols = np.clip(np.round(uv[:, 0] * (w - 1)), 0, w - 1).astype(np.int64)
    rows = np.clip(np.round((1.0 - uv[:, 1]) * (h - 1)), 0, h - 1).astype(np.int64)
    return img[rows, cols]


def _read_semantic_glb(path: Path, table: dict[int, Hm3dObject]):
    """(vertices in the file's frame, faces, face ids, vertex colours or None) of a semantic glb."""
    import trimesh

    try:
        scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for a broken file
        raise SceneError(f"cannot read HM3D semantic mesh: {exc}", path=path) from None
    keys = np.array(sorted(_pack(np.array(o.color)) for o in table.values()), dtype=np.int64)
    ids_by_key = {int(_pack(np.array(o.color))): o.instance_id for o in table.values()}
    key_ids = np.array([ids_by_key[int(k)] for k in keys], dtype=np.int32)

    def lookup(packed: np.ndarray) -> np.ndarray:
        pos = np.clip(np.searchsorted(keys, packed), 0, len(keys) - 1)
        return np.where(keys[pos] == packed, key_ids[pos], NO_OBJECT).astype(np.int32)

    verts, faces, ids, colors = [], [], [], []
    offset = 0
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        mesh = scene.geometry.get(geom_name)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        f = np.asarray(mesh.faces, dtype=np.int64)
        v = np.asarray(mesh.vertices, dtype=float) @ transform[:3, :3].T + transform[:3, 3]
        vc = None
        if mesh.visual.kind == "vertex":
            vc = np.asarray(mesh.visual.vertex_colors, dtype=np.uint8)[:, :3]
            face_ids = face_ids_from_vertex_ids(f, lookup(_pack(vc)))
        else:
            fc = _texture_face_colors(mesh, f)
            if fc is None:
                raise SceneError(f"mesh node {node!r} has neither vertex colours nor a texture: no semantic colours",
                                 path=path)
            face_ids = lookup(_pack(fc))
        verts.append(v)
        faces.append(f + offset)
        ids.append(face_ids)
        colors.append(vc if vc is not None else np.full((len(v), 3), 180, dtype=np.uint8))
        offset += len(v)
    if not faces:
        raise SceneError("file holds no triangle meshes", path=path)
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(ids), np.concatenate(colors)


def load_hm3d_scene(
    glb_path: str | Path, txt_path: str | Path | None = None, *, scene_id: str | None = None,
    config: Hm3dConfig = Hm3dConfig(),
) -> Scene:
    """An HM3D-Semantics scan as a Scene in the Habitat frame; object ids are the instance ids.

    Raises:
        SceneError: missing or malformed files, or a mesh none of whose colours the ``.txt`` lists
            (a ``.txt`` of another scan), naming the file.
    """
    glb_path = require_file(Path(glb_path), "HM3D semantic mesh (<id>.semantic.glb)")
    txt_path = require_file(Path(txt_path) if txt_path else txt_path_of(glb_path), "HM3D .semantic.txt")
    table = read_semantic_txt(txt_path)
    vertices, faces, face_ids, colors = _read_semantic_glb(glb_path, table)
    if not (face_ids != NO_OBJECT).any():
        raise SceneError(f"no face colour of the mesh is listed in {txt_path.name}: a .semantic.txt of another scan?",
                         path=glb_path)
    if config.up_axis not in ("y", "z"):
        raise SceneError(f"up axis must be 'y' or 'z', got {config.up_axis!r}", path=glb_path)
    if config.up_axis == "z":
        vertices = z_up_to_habitat(vertices)
    structural = np.array([iid for iid, o in table.items() if is_structure(o.category)], dtype=np.int32)
    face_ids = np.where(np.isin(face_ids, structural), NO_OBJECT, face_ids).astype(np.int32)
    objects: dict[int, SceneObject] = {}
    region_points: dict[int, list[np.ndarray]] = {}
    for oid, (center, extents) in face_boxes(vertices, faces, face_ids).items():
        o = table[oid]
        objects[oid] = SceneObject(oid, canonical_category(o.category) or "object", center, extents,
                                   color=np.array(o.color, dtype=np.uint8), room=f"region {o.region}")
        region_points.setdefault(o.region, []).extend([center - extents / 2, center + extents / 2])
    rooms = {f"region {r}": plane_box(np.stack(pts)) for r, pts in sorted(region_points.items()) if r >= 0}
    for oid, o in objects.items():
        if o.room not in rooms:
            objects[oid] = SceneObject(o.object_id, o.category, o.center, o.extents, o.rotation, o.color, None)
    return assemble_scene(
        scene_id=scene_id or glb_path.name, source=glb_path, vertices=vertices, faces=faces, face_ids=face_ids,
        objects=objects, rooms=rooms, vertex_colors=colors, max_degenerate_fraction=config.max_degenerate_fraction,
        floor=config.floor,
    )
