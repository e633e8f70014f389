"""Category -> object ids of a scene, for relevance on real scans.

R2R-CE and RxR-CE have no per-sub-instruction landmark ids (only our generated benchmarks do), so
on real scans "a relevant object is visible" means: an object whose category is one the
instruction manager extracted from the instruction is in view. :func:`category_object_ids` gives
those objects; names are compared after :func:`~evaltool.scenes.categories.canonical_category`
(so "sofa" in an instruction matches an MP3D ``sofa`` stored as ``couch``), and a plural falls back
to its singular ("chairs" -> "chair"). This is a weaker ground truth than landmark ids: any chair
counts for "the chair", not the one the annotator meant; say so wherever trigger P/R is reported on
real scenes (:data:`RELEVANCE_CAVEAT`).
"""

from __future__ import annotations

from collections.abc import Iterable

from evaltool.scenes.categories import canonical_category
from evaltool.scenes.scene import Scene

RELEVANCE_CAVEAT = ("relevance on real scans (R2R-CE/RxR-CE have no landmark ids): a visible object of a category "
                    "the instruction manager extracted, not the annotated landmark instance")


def objects_by_category(scene) -> dict[str, tuple[int, ...]]:
    """Category -> sorted ids of the objects of that category, of a :class:`Scene` or of a
    :class:`~evaltool.agent.truth.GroundTruth` handle (privileged; what the loop's record reads)."""
    if not isinstance(scene, Scene) and hasattr(scene, "objects_of"):
        return {c: tuple(sorted(int(i) for i in scene.objects_of(c))) for c in scene.categories}
    out: dict[str, list[int]] = {}
    for oid, obj in sorted(scene.objects.items()):
        out.setdefault(obj.category, []).append(int(oid))
    return {k: tuple(v) for k, v in out.items()}


def _singular(name: str) -> list[str]:
    if name.endswith("ies"):
        return [name[:-3] + "y"]
    if name.endswith("es"):
        return [name[:-2], name[:-1]]
    if name.endswith("s") and not name.endswith("ss"):
        return [name[:-1]]
    return []


def scene_category(categories, name: str) -> str | None:
    """The category of ``categories`` (a scene's) that an instruction's label names: itself, its
    :func:`canonical_category`, or the singular of a plural; ``None`` when the scene has none of them."""
    if name in categories:
        return name
    canon = canonical_category(name)
    if canon in categories:
        return canon
    return next((c for c in (canonical_category(alt) for alt in _singular(canon)) if c in categories), None)


def category_object_ids(scene, categories: Iterable[str]) -> dict[str, tuple[int, ...]]:
    """Each requested category (as given) -> ids of the scene's objects of it (empty where none);
    ``scene`` as for :func:`objects_by_category`."""
    table = objects_by_category(scene)
    out: dict[str, tuple[int, ...]] = {}
    for name in categories:
        cat = scene_category(table, name)
        out[name] = table[cat] if cat is not None else ()
    return out


def relevant_ids(scene, categories: Iterable[str]) -> frozenset[int]:
    """Union of the ids of every object of the given categories (a :class:`Scene` or a ground-truth
    handle): on real scans, the objects relevant to a sub-instruction with these landmark labels."""
    return frozenset(i for ids in category_object_ids(scene, categories).values() for i in ids)
