"""Write a Scene as an ordinary file: GLB (one node per object, labelled in the node ``extras``) plus
the ``<scene>.objects.json`` sidecar. :func:`evaltool.scenes.loaders.load_scene` reads both back.

The GLB is y-up as glTF specifies, which is the Habitat frame, so no conversion happens. Output is
deterministic: the same Scene gives the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.io.files import write_atomic
from evaltool.scenes.scene import NO_OBJECT, Scene
from evaltool.scenes.sidecar import sidecar_dict, sidecar_path


def _node_name(scene: Scene, oid: int) -> str:
    return "structure" if oid == NO_OBJECT else f"obj_{oid}_{scene.objects[oid].category}"


def scene_to_glb_bytes(scene: Scene) -> bytes:
    """The GLB of a scene: a ``structure`` node, then one node per object id (ascending)."""
    import trimesh

    tm_scene = trimesh.Scene()
    ids = np.asarray(scene.face_object_ids)
    for oid in np.unique(ids):
        oid = int(oid)
        sel = scene.faces[ids == oid]
        used, inverse = np.unique(sel.ravel(), return_inverse=True)
        colors = None
        if scene.vertex_colors is not None:
            rgb = np.asarray(scene.vertex_colors, dtype=np.uint8)[used]
            colors = np.concatenate([rgb, np.full((len(used), 1), 255, dtype=np.uint8)], axis=1)
        mesh = trimesh.Trimesh(
            vertices=scene.vertices[used], faces=inverse.reshape(-1, 3), vertex_colors=colors, process=False
        )
        meta: dict[str, Any] = {"object_id": oid}
        if oid != NO_OBJECT:
            meta["category"] = scene.objects[oid].category
        name = _node_name(scene, oid)
        tm_scene.add_geometry(mesh, node_name=name, geom_name=name, metadata=meta)
    return tm_scene.export(file_type="glb")


def export_scene(scene: Scene, path: str | Path, *, extra: dict[str, Any] | None = None) -> tuple[Path, Path]:
    """Write ``path`` (GLB) and its sidecar; return both paths. ``extra`` goes into the sidecar."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, scene_to_glb_bytes(scene))
    side = sidecar_path(path)
    try:
        write_atomic(side, json.dumps(sidecar_dict(scene, extra=extra), indent=1, sort_keys=False) + "\n")
    except BaseException:  # a GLB without its sidecar would look like a file the builder did not write
        path.unlink(missing_ok=True)
        raise
    return path, side
