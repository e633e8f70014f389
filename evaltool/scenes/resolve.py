"""Scene id -> mesh file under one or more scenes roots.

Layouts understood, for a root ``R``:
- the id as a relative path: ``R/<scene_id>`` (``R/mp3d/<scan>/<scan>.glb``, ``R/gen/<bench>/<name>.glb``);
- VLN-CE's MP3D/HM3D layout with ``R`` pointing inside it: ``mp3d/<scan>/<scan>.glb`` ->
  ``R/<scan>/<scan>.glb`` or ``R/<scan>.glb``;
- generated scenes ``gen/<benchmark>/<name>.glb`` -> ``R/<benchmark>/scenes/<name>.glb`` (``R`` =
  ``datasets/build``) or ``R/<name>.glb`` (``R`` = ``datasets/build/<benchmark>/scenes``).
An absolute id that exists is used as is. Where ``<scan>.glb`` is absent but its semantic mesh
(``<scan>_semantic.ply``, ``<id>.semantic.glb``) is there, that is the scene's file
(:mod:`evaltool.scenes.real`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from evaltool.errors import SceneError
from evaltool.scenes.loaders import LoadConfig, load_scene
from evaltool.scenes.real import twins
from evaltool.scenes.scene import Scene
from evaltool.scenes.sidecar import find_sidecar


def candidate_paths(scene_id: str, root: str | Path) -> list[Path]:
    """Where ``scene_id`` may lie under ``root``, most specific first."""
    root = Path(root)
    parts = [p for p in scene_id.replace("\\", "/").split("/") if p]
    out = [root.joinpath(*parts)] if parts else []
    if len(parts) == 3 and parts[0] in ("mp3d", "hm3d", "gibson"):
        out += [root / parts[1] / parts[2], root / parts[2]]
    elif len(parts) == 3 and parts[0] == "gen":
        out += [root / parts[1] / "scenes" / parts[2], root / parts[2]]
    if parts:
        out.append(root / parts[-1])
    seen: list[Path] = []
    for p in out:
        if p not in seen:
            seen.append(p)
    return seen


def resolve_scene_path(scene_id: str, roots: Sequence[str | Path] | str | Path) -> Path:
    """The mesh file of ``scene_id``.

    Raises:
        SceneError: no candidate exists (the message lists the roots and the paths tried).
    """
    if isinstance(roots, (str, Path)):
        roots = [roots]
    direct = Path(scene_id)
    if direct.is_absolute() and direct.is_file():
        return direct
    tried: list[Path] = []
    for root in roots:
        for c in candidate_paths(scene_id, root):
            if c.is_file():
                return c
            for twin in twins(c):  # a scan with its semantic mesh but without the textured glb
                if twin.is_file():
                    return twin
            tried.append(c)
    shown = ", ".join(str(t) for t in tried[:6]) + (" ..." if len(tried) > 6 else "")
    raise SceneError(
        f"unknown scene id: no mesh under scenes roots {[str(r) for r in roots]} (tried {shown})",
        record=scene_id,
    )


#: scene-id prefixes of habitat datasets whose plain ``.glb`` files are z-up (gravity -Z)
Z_UP_DATASETS = ("mp3d", "hm3d", "gibson")


def open_scene(scene_id: str, roots: Sequence[str | Path] | str | Path, config: LoadConfig | None = None) -> Scene:
    """Resolve and load a scene by id; the Scene keeps ``scene_id`` as given.

    A plain ``.glb`` of an ``mp3d/``, ``hm3d/`` or ``gibson/`` id without a sidecar is read z-up, as
    habitat reads it (its default glb stage frame: up ``+Z``, front ``+Y``).
    """
    path = resolve_scene_path(scene_id, roots)
    config = config or LoadConfig()
    first = scene_id.replace("\\", "/").lstrip("/").split("/", 1)[0]
    if (config.up_axis is None and first in Z_UP_DATASETS and path.suffix.lower() == ".glb"
            and find_sidecar(path) is None):
        config = replace(config, up_axis="z")
    return load_scene(path, scene_id=scene_id, config=config)
