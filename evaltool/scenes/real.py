"""Which files of a real scan to load: habitat's MP3D and HM3D layouts, by file name.

For a mesh path ``dir/<name>``:

- ``<scan>_semantic.ply``, or ``<scan>.glb`` with ``<scan>_semantic.ply`` beside it: MP3D
  (:mod:`evaltool.scenes.mp3d`; the ``.house`` file must be there too);
- ``<id>.semantic.glb``, or ``<id>.glb`` / ``<id>.basis.glb`` with ``<id>.semantic.glb`` beside it:
  HM3D-Semantics (:mod:`evaltool.scenes.hm3d`; the ``.semantic.txt`` must be there too);
- anything else: not a real scan with annotations (:func:`semantic_files` gives ``None``).

A ``<scan>.navmesh`` (habitat's Recast navmesh) is never read: distances come from our navigable
map (:func:`navmesh_note` says so in run manifests).
"""

from __future__ import annotations

from pathlib import Path

from evaltool.scenes.hm3d import load_hm3d_scene
from evaltool.scenes.mp3d import load_mp3d_scene
from evaltool.scenes.scene import Scene

MP3D, HM3D = "mp3d", "hm3d"


def _base(name: str) -> str:
    for suffix in ("_semantic.ply", ".semantic.glb", ".basis.glb", ".glb"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name.split(".", 1)[0]


def semantic_files(mesh_path: str | Path) -> tuple[str, Path] | None:
    """``(kind, semantic mesh path)`` of the scan a mesh path belongs to, or ``None``."""
    p = Path(mesh_path)
    base = _base(p.name)
    if p.name.endswith("_semantic.ply"):
        return MP3D, p
    if p.name.endswith(".semantic.glb"):
        return HM3D, p
    if p.suffix.lower() == ".glb":
        if (ply := p.with_name(f"{base}_semantic.ply")).is_file():
            return MP3D, ply
        if (glb := p.with_name(f"{base}.semantic.glb")).is_file():
            return HM3D, glb
    return None


def twins(mesh_path: str | Path) -> list[Path]:
    """The semantic meshes that stand for ``mesh_path`` when that file itself is absent."""
    p = Path(mesh_path)
    if p.suffix.lower() != ".glb" or p.name.endswith(".semantic.glb"):
        return []
    base = _base(p.name)
    return [p.with_name(f"{base}_semantic.ply"), p.with_name(f"{base}.semantic.glb")]


def load_real_scene(kind: str, path: Path, scene_id: str | None = None) -> Scene:
    """Load a real scan's semantic mesh and annotations (MP3D or HM3D)."""
    if kind == MP3D:
        return load_mp3d_scene(path, scene_id=scene_id)
    return load_hm3d_scene(path, scene_id=scene_id)


def navmesh_note(scene_source: str | Path | None) -> str | None:
    """A line for the manifest when habitat's ``.navmesh`` lies beside the scan (it is not read)."""
    if not scene_source:
        return None
    p = Path(scene_source)
    base = _base(p.name)
    for cand in (p.with_name(f"{base}.navmesh"), p.with_name(f"{base}.basis.navmesh")):
        if cand.is_file():
            return (f"{cand.name} present but not read: distances use evaltool's navigable-map geodesic, "
                    "which differs from habitat's navmesh geodesic")
    return None
