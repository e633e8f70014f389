"""Matterport3D scans as habitat ships them: ``<scan>_semantic.ply`` + ``<scan>.house`` -> a Scene.

Files (habitat's MP3D layout ``mp3d/<scan>/``; formats from the Matterport3D README
"house_segmentations" and habitat-sim's ``Mp3dSemanticScene`` / ``Mp3dInstanceMeshData``):

- ``<scan>_semantic.ply``: binary PLY, vertices ``x y z`` (float) ``red green blue`` (uchar), faces
  ``vertex_indices`` and an int ``object_id`` = the index of an ``O`` line of the ``.house`` file
  (-1: no object). A per-vertex ``object_id`` (what newer habitat converts the face ids to) is read
  too; a face then takes the id its vertices share. z-up (gravity -Z).
- ``<scan>.house`` (first line ``ASCII 1.1``), whitespace-separated records: ``C category_index
  mapping_index raw_name mpcat40_index mpcat40_name ...`` (``#`` for spaces in names), ``R
  region_index level_index 0 0 label px py pz xlo ylo zlo xhi yhi zhi ...`` (label: a one-letter room
  code, :data:`REGION_LABELS`), ``O object_index region_index category_index px py pz a0x a0y a0z a1x
  a1y a1z r0 r1 r2 ...`` (an oriented box: centre, two axes, half sizes). Same z-up frame.

Transform (habitat: ``quatf::FromTwoVectors(-Z, gravity)``, a -90 deg turn about X): every position
``(x, y, z) -> (x, z, -y)``; box axes turn the same way (the third is ``a0 x a1``), half sizes stay
in the box's own frame (extents = 2 r). Region boxes are turned and re-sorted to min/max.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaltool.errors import ConfigError, SceneError
from evaltool.scenes.categories import canonical_category, is_structure, normalise_category
from evaltool.scenes.floor import FloorConfig
from evaltool.scenes.meshfiles import read_ply, z_up_to_habitat
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject
from evaltool.scenes.semantic import (
    assemble_scene,
    object_colors,
    plane_box,
    require_file,
    unique_room_names,
)

HOUSE_HEADER = "ASCII 1.1"
SEMANTIC_PLY_SUFFIX = "_semantic.ply"

#: MP3D region label codes (Matterport3D README); "-" and "Z" (junk) name no room
REGION_LABELS: dict[str, str] = {
    "a": "bathroom", "b": "bedroom", "c": "closet", "d": "dining room", "e": "entryway", "f": "family room",
    "g": "garage", "h": "hallway", "i": "library", "j": "laundry room", "k": "kitchen", "l": "living room",
    "m": "meeting room", "n": "lounge", "o": "office", "p": "porch", "r": "rec room", "s": "stairs",
    "t": "toilet", "u": "utility room", "v": "tv room", "w": "gym", "x": "outdoor", "y": "balcony",
    "z": "other room", "B": "bar", "C": "classroom", "D": "dining booth", "S": "spa",
}

#: z-up -> Habitat (:func:`~evaltool.scenes.meshfiles.z_up_to_habitat`) as a matrix on column vectors
Z_UP_TO_HABITAT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Mp3dConfig:
    """How an MP3D scan becomes a Scene.

    Attributes:
        category: which ``.house`` name an object gets before :func:`canonical_category`: ``raw``
            (the annotator's, e.g. ``kitchen counter``) or ``mpcat40`` (the 40-class name, e.g. ``counter``).
        max_degenerate_fraction: share of zero-area triangles (0-1) dropped silently; more is an error.
            Looser than for exported meshes (0.01): scans carry slivers, and a zero-area face changes
            no ray cast.
        floor: floor-height estimation.
    """

    category: str = "raw"
    max_degenerate_fraction: float = 0.05
    floor: FloorConfig = field(default_factory=FloorConfig)

    def __post_init__(self):
        if self.category not in ("raw", "mpcat40"):
            raise ConfigError(f"mp3d category must be 'raw' or 'mpcat40', got {self.category!r}")


@dataclass(frozen=True)
class HouseRegion:
    index: int
    level: int
    code: str
    #: (2, 3) Habitat-frame box [min, max]
    box: np.ndarray


@dataclass(frozen=True)
class HouseObject:
    index: int
    region: int
    category: int
    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray


@dataclass
class House:
    """The parts of a ``.house`` file a Scene needs, in the Habitat frame."""

    name: str = ""
    #: category index -> (raw name, mpcat40 name), both normalised
    categories: dict[int, tuple[str, str]] = field(default_factory=dict)
    regions: dict[int, HouseRegion] = field(default_factory=dict)
    objects: dict[int, HouseObject] = field(default_factory=dict)


def _floats(tokens: list[str], start: int, n: int, *, path: Path, record: str) -> np.ndarray:
    try:
        vals = np.array([float(t) for t in tokens[start:start + n]], dtype=float)
    except ValueError:
        raise SceneError(f"expected {n} numbers from field {start}, got {tokens[start:start + n]}", path=path,
                         record=record) from None
    if not np.isfinite(vals).all():
        raise SceneError(f"non-finite number in fields {start}-{start + n - 1}: {tokens[start:start + n]}", path=path,
                         record=record)
    return vals


def _int(tokens: list[str], i: int, *, path: Path, record: str) -> int:
    try:
        return int(tokens[i])
    except ValueError:
        raise SceneError(f"field {i} must be an integer, got {tokens[i]!r}", path=path, record=record) from None


_MIN_FIELDS = {"C": 6, "R": 15, "O": 16}


def read_house(path: str | Path) -> House:
    """Parse a ``.house`` file (categories, regions, objects; other records are skipped).

    Raises:
        SceneError: unreadable file, wrong header, a short or non-numeric record, an object naming a
            region or category the file does not define, or an out-of-order index; the message
            names the file and the line.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read MP3D .house file: {exc}", path=path) from None
    if not lines or lines[0].strip() != HOUSE_HEADER:
        first = lines[0][:40] if lines else ""
        raise SceneError(f"not an MP3D .house file: first line is {first!r}, expected {HOUSE_HEADER!r}", path=path)
    house = House()
    refs: list[tuple[int, int, int]] = []
    for n, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens:
            continue
        kind, record = tokens[0], f"line {n} ({tokens[0]})"
        need = _MIN_FIELDS.get(kind)
        if kind == "H" and len(tokens) > 1:
            house.name = tokens[1]
        if need is None:
            continue
        if len(tokens) < need:
            raise SceneError(f"{kind} record has {len(tokens)} fields, expected at least {need}", path=path, record=record)
        if kind == "C":
            idx = _int(tokens, 1, path=path, record=record)
            house.categories[idx] = (normalise_category(tokens[3]), normalise_category(tokens[5]))
        elif kind == "R":
            idx = _int(tokens, 1, path=path, record=record)
            if idx in house.regions or idx < 0:
                raise SceneError(f"region index {idx} is negative or repeated", path=path, record=record)
            corners = z_up_to_habitat(_floats(tokens, 9, 6, path=path, record=record).reshape(2, 3))
            house.regions[idx] = HouseRegion(idx, _int(tokens, 2, path=path, record=record), tokens[5][0],
                                              np.stack([corners.min(axis=0), corners.max(axis=0)]))
        else:  # "O"
            idx = _int(tokens, 1, path=path, record=record)
            if idx in house.objects or idx < 0:
                raise SceneError(f"object index {idx} is negative or repeated", path=path, record=record)
            region, category = _int(tokens, 2, path=path, record=record), _int(tokens, 3, path=path, record=record)
            refs.append((n, region, category))
            vals = _floats(tokens, 4, 12, path=path, record=record)
            a0, a1 = Z_UP_TO_HABITAT @ vals[3:6], Z_UP_TO_HABITAT @ vals[6:9]
            norms = np.linalg.norm([a0, a1], axis=1)
            if (norms < 1e-9).any():
                raise SceneError("object box has a zero-length axis", path=path, record=record)
            a0, a1 = a0 / norms[0], a1 / norms[1]
            rot = np.stack([a0, a1, np.cross(a0, a1)], axis=1)
            house.objects[idx] = HouseObject(idx, region, category, z_up_to_habitat(vals[0:3]), rot, 2.0 * np.abs(vals[9:12]))
    for n, region, category in refs:  # regions and categories may follow the objects naming them
        if region >= 0 and region not in house.regions:
            raise SceneError(f"object names region {region}, which no R record defines", path=path, record=f"line {n} (O)")
        if category >= 0 and category not in house.categories:
            raise SceneError(f"object names category {category}, which no C record defines", path=path,
                             record=f"line {n} (O)")
    return house


def _ply_ids(path: Path):
    """(vertices z-up, faces, face ids, vertex colours) of a semantic PLY (trimesh reads it)."""
    raw = read_ply(path)
    face_ids = raw.face_ids
    if face_ids is None:
        raise SceneError("MP3D semantic PLY has no object_id property (per face or per vertex)", path=path)
    return raw.vertices, raw.faces, face_ids, raw.vertex_colors


def house_path_of(ply_path: str | Path) -> Path:
    """``dir/<scan>_semantic.ply`` -> ``dir/<scan>.house``."""
    p = Path(ply_path)
    stem = p.name[: -len(SEMANTIC_PLY_SUFFIX)] if p.name.endswith(SEMANTIC_PLY_SUFFIX) else p.stem
    return p.with_name(f"{stem}.house")


def load_mp3d_scene(
    ply_path: str | Path, house_path: str | Path | None = None, *, scene_id: str | None = None,
    config: Mp3dConfig = Mp3dConfig(),
) -> Scene:
    """An MP3D scan (semantic PLY + .house) as a Scene in the Habitat frame.

    Object ids are the ``.house`` object indices (habitat's semantic sensor shows the same ids);
    objects of structure categories (wall, floor, ceiling, unlabelled) become structure.

    Raises:
        SceneError: a missing, unreadable or inconsistent PLY or ``.house`` file (face ids the
            ``.house`` does not define: a file of another scan), naming the file.
    """
    ply_path = require_file(Path(ply_path), "MP3D semantic mesh (<scan>_semantic.ply)")
    house_path = require_file(Path(house_path) if house_path else house_path_of(ply_path), "MP3D .house file")
    house = read_house(house_path)
    vertices, faces, face_ids, colors = _ply_ids(ply_path)
    vertices = z_up_to_habitat(vertices)
    labelled = np.unique(face_ids[face_ids != NO_OBJECT])
    unknown = labelled[~np.isin(labelled, np.array(sorted(house.objects), dtype=np.int64))]
    if len(unknown):
        raise SceneError(f"face object id {int(unknown[0])} is not an object of {house_path.name} ({len(unknown)} ids "
                         f"of the mesh are not; it defines {len(house.objects)}): a .house file of another scan?",
                         path=ply_path)
    labelled_regions = [r for _, r in sorted(house.regions.items()) if r.code in REGION_LABELS]
    names = dict(zip((r.index for r in labelled_regions),
                     unique_room_names([REGION_LABELS[r.code] for r in labelled_regions]), strict=True))
    rooms = {names[r.index]: plane_box(r.box) for r in labelled_regions}
    structural: list[int] = []
    objects: dict[int, SceneObject] = {}
    for o in house.objects.values():
        raw, mpcat = house.categories.get(o.category, ("", ""))
        source = raw if config.category == "raw" and raw else mpcat
        if is_structure(source) or is_structure(mpcat):
            structural.append(o.index)
            continue
        objects[o.index] = SceneObject(o.index, canonical_category(source) or "object", o.center, o.extents,
                                       rotation=o.rotation, room=names.get(o.region))
    face_ids = np.where(np.isin(face_ids, np.array(structural, dtype=np.int64)), NO_OBJECT, face_ids).astype(np.int32)
    for oid, rgb in object_colors(faces, face_ids, colors).items():
        o = objects[oid]
        objects[oid] = SceneObject(o.object_id, o.category, o.center, o.extents, o.rotation, rgb, o.room)
    return assemble_scene(
        scene_id=scene_id or ply_path.name, source=ply_path, vertices=vertices, faces=faces, face_ids=face_ids,
        objects=objects, rooms=rooms, vertex_colors=colors, max_degenerate_fraction=config.max_degenerate_fraction,
        floor=config.floor,
    )
