"""Validation of a Scene's triangles before the simulator builds anything on them.

The mesh checks are the scenes package's (:func:`evaltool.scenes.validate.check_mesh`: empty mesh,
NaN/inf vertices, indices out of range, too many zero-area triangles); this adds what the simulator
needs of a Scene record on top (per-face ids aligned with the faces). A few zero-area triangles that
the check tolerates stay in the ray-casting scene: rays never hit them.
"""

from __future__ import annotations

import numpy as np

from evaltool.errors import SceneError
from evaltool.scenes.scene import Scene
from evaltool.scenes.validate import check_mesh


def scene_label(scene: Scene) -> str:
    """What error messages call a scene: its file where it has one, else its id."""
    return scene.source or scene.scene_id


def check_scene(scene: Scene) -> None:
    """Raise :class:`SceneError` (naming the scene's file or id) on geometry the simulator cannot use."""
    where = scene_label(scene)
    check_mesh(np.asarray(scene.vertices), np.asarray(scene.faces), path=where)
    ids = np.asarray(scene.face_object_ids)
    if ids.shape != (len(scene.faces),):
        raise SceneError(f"face_object_ids has shape {ids.shape}, expected ({len(scene.faces)},)", path=where)
