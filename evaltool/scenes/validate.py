"""Mesh sanity checks: what makes a triangle mesh unusable as a scene, reported as ``SceneError``.

Non-finite vertices, face indices out of range and an empty mesh are errors. Zero-area (degenerate)
triangles are dropped when they are a small fraction of the mesh (scans have a few), an error
otherwise; :func:`check_mesh` returns the mask of faces to keep.
"""

from __future__ import annotations

import numpy as np

from evaltool.errors import SceneError

#: triangles with less area than this (m^2) are degenerate
DEGENERATE_AREA = 1e-10


def triangle_areas_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F,) areas (m^2) and (F, 3) unit normals (zero where degenerate) of the triangles."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    normals = np.divide(cross, norm[:, None], out=np.zeros_like(cross), where=norm[:, None] > 0)
    return 0.5 * norm, normals


def check_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    path: object | None = None,
    max_degenerate_fraction: float = 0.01,
) -> np.ndarray:
    """Validate a mesh; return the (F,) bool mask of non-degenerate faces.

    Raises:
        SceneError: empty mesh, NaN/inf vertices, out-of-range indices, or more than
            ``max_degenerate_fraction`` of the faces degenerate. The message names ``path``.
    """
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise SceneError(f"mesh has no vertices (vertex array shape {v.shape})", path=path)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise SceneError(f"mesh has no triangles (face array shape {f.shape})", path=path)
    bad_vertex = ~np.isfinite(v).all(axis=1)
    if bad_vertex.any():
        first = int(np.flatnonzero(bad_vertex)[0])
        raise SceneError(
            f"{int(bad_vertex.sum())} of {len(v)} vertices are NaN or infinite (first: vertex {first} = "
            f"{v[first].tolist()})",
            path=path,
        )
    if f.min() < 0 or f.max() >= len(v):
        raise SceneError(f"face indices out of range: [{int(f.min())}, {int(f.max())}] for {len(v)} vertices", path=path)
    areas, _ = triangle_areas_normals(v.astype(float), f)
    keep = areas > DEGENERATE_AREA
    n_bad = int((~keep).sum())
    if n_bad and n_bad > max_degenerate_fraction * len(f):
        first = int(np.flatnonzero(~keep)[0])
        raise SceneError(
            f"{n_bad} of {len(f)} triangles are degenerate (zero area; first: face {first}); at most "
            f"{max_degenerate_fraction:.1%} are tolerated",
            path=path,
        )
    return keep
