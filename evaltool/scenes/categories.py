"""Category names of real scans -> the names our instruction manager and segmenters use.

MP3D ``.house`` files carry a raw annotator category (``C`` lines, ``#`` for spaces, e.g.
``kitchen#counter``) and its mpcat40 class (``sofa``, ``tv_monitor``, ``chest_of_drawers``); HM3D's
``.semantic.txt`` carries a free-text category. :func:`canonical_category` normalises a name (lower
case; ``#``, ``_`` and runs of spaces become one space) and maps it through :data:`CATEGORY_MAP`
onto the vocabulary of the generated benchmarks (``evaltool/scenes/generator/catalogue.py``);
names the table does not list pass through normalised, so nothing is dropped or guessed.

:data:`STRUCTURE_CATEGORIES` are surfaces, not objects: their faces load as structure
(``NO_OBJECT``), as in the generated scenes, so an oracle segmenter never reports a wall.
"""

from __future__ import annotations

import re

#: normalised source name -> our name (the table in docs/real-scenes.md)
CATEGORY_MAP: dict[str, str] = {
    "sofa": "couch",
    "sectional": "couch",
    "arm chair": "armchair",
    "tv monitor": "tv",
    "television": "tv",
    "tv screen": "tv",
    "chest of drawers": "dresser",
    "drawers": "dresser",
    "shelving": "shelf",
    "shelves": "shelf",
    "bookshelf": "shelf",
    "bookcase": "shelf",
    "picture": "painting",
    "art": "painting",
    "counter": "kitchen counter",
    "countertop": "kitchen counter",
    "kitchen island": "kitchen counter",
    "fridge": "refrigerator",
    "stove": "oven",
    "night stand": "nightstand",
    "bedside table": "nightstand",
    "end table": "side table",
    "desk chair": "office chair",
    "trashcan": "trash can",
    "trash bin": "trash can",
    "garbage can": "trash can",
    "wastebasket": "trash can",
    "washer": "washing machine",
    "potted plant": "plant",
    "flower pot": "plant",
    "lighting": "lamp",
    "table lamp": "lamp",
    "floor lamp": "lamp",
    "tub": "bathtub",
    "bath": "bathtub",
    "carpet": "rug",
    "closet": "wardrobe",
}

#: categories whose faces are structure, not objects (after :func:`normalise_category`)
STRUCTURE_CATEGORIES: frozenset[str] = frozenset(
    {"wall", "floor", "ceiling", "void", "unlabeled", "unlabelled", "unknown", "remove", "no label", ""}
)

_SPACES = re.compile(r"\s+")


def normalise_category(name: str) -> str:
    """``"Kitchen#Counter"`` -> ``"kitchen counter"``; ``"tv_monitor"`` -> ``"tv monitor"``."""
    return _SPACES.sub(" ", str(name).replace("#", " ").replace("_", " ")).strip().lower()


def canonical_category(name: str) -> str:
    """The name our components use for a source category (unmapped names pass through normalised)."""
    n = normalise_category(name)
    return CATEGORY_MAP.get(n, n)


def is_structure(name: str) -> bool:
    """Whether a source category is a surface (wall, floor, ceiling, unlabelled)."""
    return normalise_category(name) in STRUCTURE_CATEGORIES
