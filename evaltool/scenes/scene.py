"""The Scene record: a triangle mesh (Habitat frame, y up, metres) plus labelled object instances."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: face label of geometry that belongs to no object (walls, floor, unlabelled meshes)
NO_OBJECT = -1


@dataclass(frozen=True)
class SceneObject:
    """One labelled object instance.

    Attributes:
        object_id: instance id (>= 0), the value in ``Scene.face_object_ids``.
        category: e.g. ``"couch"``.
        center: (3,) box centre (m, Habitat frame).
        extents: (3,) full box side lengths (m) in the box's own frame.
        rotation: (3, 3) box orientation (columns: box axes in the world); identity = axis-aligned.
        color: (3,) uint8 RGB of the instance (renders and legible BEV labels).
        room: the room the object stands in, where the scene knows it.
    """

    object_id: int
    category: str
    center: np.ndarray
    extents: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    color: np.ndarray = field(default_factory=lambda: np.array([180, 180, 180], dtype=np.uint8))
    room: str | None = None


@dataclass(frozen=True)
class Scene:
    """A triangle mesh with per-face object ids.

    Attributes:
        scene_id: e.g. ``"gen/r2r/scene_0007"`` or ``"mp3d/<scan>/<scan>.glb"``.
        vertices: (V, 3) float64 metres, Habitat frame (y up).
        faces: (F, 3) int64 vertex indices.
        face_object_ids: (F,) int32 object id of each face, ``NO_OBJECT`` for structure.
        objects: object id -> SceneObject.
        floor_heights: floor levels (m, y) from lowest to highest.
        vertex_colors: (V, 3) uint8, where the mesh carries colours.
        source: the file the scene was loaded from, or ``None`` for a generated one.
        rooms: room name -> (2, 2) plane box ``[[x2_min, y2_min], [x2_max, y2_max]]``, where known.
    """

    scene_id: str
    vertices: np.ndarray
    faces: np.ndarray
    face_object_ids: np.ndarray
    objects: dict[int, SceneObject]
    floor_heights: tuple[float, ...]
    vertex_colors: np.ndarray | None = None
    source: str | None = None
    rooms: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds ``[min, max]`` of the vertices."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def labelled(self) -> bool:
        return bool(self.objects)
