"""Shared steps of the real-scan loaders (MP3D, HM3D): per-vertex ids -> per-face ids, object
colours and boxes from faces, rooms from boxes, and the final :class:`Scene`.

Every input here is already in the Habitat frame (y up); the loaders convert first.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evaltool.data.pose import habitat_to_plane
from evaltool.errors import SceneError
from evaltool.scenes.floor import FloorConfig, estimate_floor_heights
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject
from evaltool.scenes.validate import check_mesh


def face_ids_from_vertex_ids(faces: np.ndarray, vertex_ids: np.ndarray) -> np.ndarray:
    """(F,) id of each face from (V,) per-vertex ids: the id two or three of its vertices share, else
    its first vertex's (habitat's semantic shader shows the provoking vertex's id on such faces)."""
    a, b, c = np.asarray(vertex_ids)[np.asarray(faces)].T
    return np.where((a == b) | (a == c), a, np.where(b == c, b, a)).astype(np.int32)


def object_colors(faces: np.ndarray, face_ids: np.ndarray, vertex_colors: np.ndarray | None) -> dict[int, np.ndarray]:
    """Object id -> (3,) uint8 mean colour of its faces' vertices (empty without vertex colours)."""
    if vertex_colors is None:
        return {}
    ids = np.asarray(face_ids)
    keep = ids != NO_OBJECT
    if not keep.any():
        return {}
    uniq, inv = np.unique(ids[keep], return_inverse=True)
    face_rgb = np.asarray(vertex_colors, dtype=float)[np.asarray(faces)[keep]].mean(axis=1)
    counts = np.bincount(inv, minlength=len(uniq)).astype(float)
    sums = np.stack([np.bincount(inv, weights=face_rgb[:, k], minlength=len(uniq)) for k in range(3)], axis=1)
    means = np.clip(np.round(sums / counts[:, None]), 0, 255).astype(np.uint8)
    return {int(u): means[i] for i, u in enumerate(uniq)}


def plane_box(points_habitat: np.ndarray) -> np.ndarray:
    """(2, 2) plane box ``[[x2_min, y2_min], [x2_max, y2_max]]`` of Habitat points."""
    p = habitat_to_plane(np.asarray(points_habitat, dtype=float).reshape(-1, 3))
    return np.stack([p.min(axis=0), p.max(axis=0)])


def assemble_scene(
    *,
    scene_id: str,
    source: Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    face_ids: np.ndarray,
    objects: dict[int, SceneObject],
    rooms: dict[str, np.ndarray],
    vertex_colors: np.ndarray | None,
    max_degenerate_fraction: float = 0.01,
    floor: FloorConfig | None = None,
) -> Scene:
    """Validate the mesh (dropping a few degenerate faces) and estimate floors; ``vertices`` are Habitat."""
    keep = check_mesh(vertices, faces, path=source, max_degenerate_fraction=max_degenerate_fraction)
    faces, face_ids = np.asarray(faces, dtype=np.int64)[keep], np.asarray(face_ids, dtype=np.int32)[keep]
    floors = estimate_floor_heights(vertices, faces, config=floor or FloorConfig(), path=source)
    return Scene(
        scene_id=scene_id,
        vertices=np.asarray(vertices, dtype=float),
        faces=faces,
        face_object_ids=face_ids,
        objects=dict(sorted(objects.items())),
        floor_heights=tuple(floors),
        vertex_colors=vertex_colors,
        source=str(source),
        rooms=rooms,
    )


def unique_room_names(labels: list[str]) -> list[str]:
    """``["bedroom", "hallway", "bedroom"]`` -> ``["bedroom", "hallway", "bedroom 2"]``."""
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label} {seen[label]}")
    return out


def require_file(path: Path, what: str) -> Path:
    """``path`` when it is a file, else one :class:`SceneError` naming it and what it is."""
    if not path.is_file():
        raise SceneError(f"{what} is missing (expected next to the scan's mesh)", path=path)
    return path
