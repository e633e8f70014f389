"""The JSON objects sidecar ``<scene>.objects.json``: object ids -> categories and boxes.

Schema (``format`` ``"evaltool-scene-objects"``, ``version`` 1)::

    {"format": "evaltool-scene-objects", "version": 1, "scene_id": "gen/gen-r2r/scene_01000.glb",
     "up_axis": "y", "floor_heights": [0.0],
     "rooms": {"kitchen": [[x2_min, y2_min], [x2_max, y2_max]], ...},
     "objects": [{"object_id": 3, "category": "couch", "center": [x, y, z], "extents": [w, h, d],
                  "rotation": [[...], [...], [...]], "color": [r, g, b], "room": "living room"}, ...],
     "generator": {...}}

Only ``objects[].object_id`` and ``objects[].category`` are required; coordinates are metres in the
scene's Habitat frame (after the loader's up-axis conversion). ``floor_heights``, ``rooms`` and
``up_axis`` are optional.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import SceneError
from evaltool.io.jsonfiles import loads
from evaltool.scenes.scene import Scene, SceneObject

SIDECAR_FORMAT = "evaltool-scene-objects"
SIDECAR_VERSION = 1
SIDECAR_SUFFIX = ".objects.json"


def sidecar_path(mesh_path: str | Path) -> Path:
    """``dir/name.glb`` -> ``dir/name.objects.json`` (``dir/a.mesh.ply`` -> ``dir/a.mesh.objects.json``)."""
    p = Path(mesh_path)
    return p.with_name(p.name[: -len(p.suffix)] + SIDECAR_SUFFIX if p.suffix else p.name + SIDECAR_SUFFIX)


def find_sidecar(mesh_path: str | Path) -> Path | None:
    """The sidecar next to a mesh, trying ``name.objects.json`` then ``<first stem>.objects.json``."""
    p = Path(mesh_path)
    for c in (sidecar_path(p), p.with_name(p.name.split(".", 1)[0] + SIDECAR_SUFFIX)):
        if c.is_file():
            return c
    return None


def _vec(value: Any, n: int, *, path: Path, record: str, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise SceneError(f"{name} must be {n} finite numbers, got {value!r}", path=path, record=record)
    return arr


def read_sidecar(path: str | Path) -> dict[str, Any]:
    """Parse and validate a sidecar; objects come back as ``{id: SceneObject or partial dict}``.

    Returns a dict with ``objects`` (id -> SceneObject; boxes missing in the file are zero-size and
    flagged in ``boxless``), ``floor_heights``, ``rooms``, ``up_axis``, ``scene_id``.
    """
    path = Path(path)
    try:
        doc = loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SceneError(f"cannot read objects sidecar: {exc}", path=path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("objects"), list):
        raise SceneError('objects sidecar must be a JSON object with an "objects" list', path=path)
    if doc.get("version", SIDECAR_VERSION) != SIDECAR_VERSION:
        raise SceneError(f"sidecar version {doc.get('version')!r} is not {SIDECAR_VERSION}", path=path)
    objects: dict[int, SceneObject] = {}
    boxless: set[int] = set()
    for i, rec in enumerate(doc["objects"]):
        record = f"objects[{i}]"
        if not isinstance(rec, dict) or "object_id" not in rec or "category" not in rec:
            raise SceneError('each object needs "object_id" and "category"', path=path, record=record)
        oid = rec["object_id"]
        if not isinstance(oid, int) or isinstance(oid, bool) or oid < 0:
            raise SceneError(f"object_id must be an int >= 0, got {oid!r}", path=path, record=record)
        if oid in objects:
            raise SceneError(f"duplicate object_id {oid}", path=path, record=record)
        has_box = "center" in rec and "extents" in rec
        if not has_box:
            boxless.add(oid)
        rot = np.asarray(rec.get("rotation", np.eye(3)), dtype=float)
        if rot.shape != (3, 3):
            raise SceneError(f"rotation must be 3x3, got shape {rot.shape}", path=path, record=record)
        objects[oid] = SceneObject(
            object_id=oid,
            category=str(rec["category"]),
            center=_vec(rec["center"], 3, path=path, record=record, name="center") if has_box else np.zeros(3),
            extents=_vec(rec["extents"], 3, path=path, record=record, name="extents") if has_box else np.zeros(3),
            rotation=rot,
            color=np.asarray(rec.get("color", [180, 180, 180]), dtype=np.uint8),
            room=rec.get("room"),
        )
    rooms = {str(k): np.asarray(v, dtype=float).reshape(2, 2) for k, v in (doc.get("rooms") or {}).items()}
    floors = doc.get("floor_heights")
    return {
        "objects": objects,
        "boxless": boxless,
        "floor_heights": tuple(float(h) for h in floors) if floors else None,
        "rooms": rooms,
        "up_axis": doc.get("up_axis"),
        "scene_id": doc.get("scene_id"),
    }


def sidecar_dict(scene: Scene, *, up_axis: str = "y", extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The sidecar document of a scene (objects sorted by id, plain JSON types)."""

    def r(x) -> list:
        return np.round(np.asarray(x, dtype=float), 6).tolist()

    doc: dict[str, Any] = {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "scene_id": scene.scene_id,
        "up_axis": up_axis,
        "floor_heights": [round(float(h), 6) for h in scene.floor_heights],
        "rooms": {name: r(box) for name, box in scene.rooms.items()},
        "objects": [
            {
                "object_id": int(o.object_id),
                "category": o.category,
                "center": r(o.center),
                "extents": r(o.extents),
                "rotation": r(o.rotation),
                "color": [int(c) for c in o.color],
                "room": o.room,
            }
            for _, o in sorted(scene.objects.items())
        ],
    }
    if extra:
        doc.update(extra)
    return doc
