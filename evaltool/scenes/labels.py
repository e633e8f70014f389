"""Between per-face object ids and object boxes: boxes of labelled faces, labels of faces in boxes."""

from __future__ import annotations

import numpy as np

from evaltool.scenes.scene import NO_OBJECT, SceneObject


def face_boxes(vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Object id -> (centre, extents) of the axis-aligned box of its faces' vertices."""
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    ids = np.asarray(face_ids)
    for oid in np.unique(ids[ids != NO_OBJECT]):
        pts = vertices[faces[ids == oid].ravel()]
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        out[int(oid)] = (0.5 * (lo + hi), hi - lo)
    return out


def faces_in_boxes(vertices: np.ndarray, faces: np.ndarray, objects: dict[int, SceneObject]) -> np.ndarray:
    """(F,) object id of each face whose centroid lies in an object's (oriented) box; the smallest box
    wins where boxes overlap; ``NO_OBJECT`` elsewhere."""
    centroids = vertices[faces].mean(axis=1)
    ids = np.full(len(faces), NO_OBJECT, dtype=np.int32)
    best = np.full(len(faces), np.inf)
    for oid, obj in sorted(objects.items()):
        ext = np.asarray(obj.extents, dtype=float)
        if not (ext > 0).all():
            continue
        local = (centroids - np.asarray(obj.center, dtype=float)) @ np.asarray(obj.rotation, dtype=float)
        inside = (np.abs(local) <= 0.5 * ext + 1e-6).all(axis=1)
        vol = float(np.prod(ext))
        take = inside & (vol < best)
        ids[take] = oid
        best[take] = vol
    return ids
