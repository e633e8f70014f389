"""Between per-face object ids and object boxes: boxes of labelled faces, labels of faces in boxes."""

from __future__ import annotations

import numpy as np

from evaltool.scenes.scene import NO_OBJECT, SceneObject


def face_boxes(vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Object id -> (centre, extents) of the axis-aligned box of its faces' vertices (one sort and a
    min/max ``reduceat`` over all faces, so a million-face scan with hundreds of objects is one pass)."""
    ids = np.asarray(face_ids)
    keep = ids != NO_OBJECT
    if not keep.any():
        return {}
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces)[keep]]  # (k, 3, 3)
    order = np.argsort(ids[keep], kind="stable")
    sorted_ids = ids[keep][order]
    uniq, first = np.unique(sorted_ids, return_index=True)
    lo = np.minimum.reduceat(tri.min(axis=1)[order], first, axis=0)
    hi = np.maximum.reduceat(tri.max(axis=1)[order], first, axis=0)
    return {int(oid): (0.5 * (lo[i] + hi[i]), hi[i] - lo[i]) for i, oid in enumerate(uniq)}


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
