"""The furniture catalogue: categories, realistic sizes (m), shapes, placement rules, colours, and
which room types hold them.

Sizes are ranges of width (along the object's front), depth (front to back) and height, in metres,
from common furniture dimensions (a couch 1.8-2.3 m wide, a dining table 0.74-0.78 m high, a
refrigerator 1.7-1.9 m high, ...). Placement kinds:

- ``wall``: back against a wall, facing into the room; ``corner``: the same, at a wall's end;
- ``centre``: near the room centre; ``rug``: flat on the floor, collides only with other rugs;
- ``mounted``: on a wall at ``elevation`` (m, bottom edge), no floor footprint;
- ``around:<parent>`` (chairs round a table), ``front:<parent>`` (a stool at a counter),
  ``beside:<parent>`` (a nightstand by the bed), ``on:<parent>`` (a tv on its stand).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: (name, RGB) palette; instances pick from their category's subset and are named by nearest colour
COLORS: dict[str, tuple[int, int, int]] = {
    "grey": (128, 128, 132),
    "dark grey": (70, 70, 74),
    "white": (236, 236, 230),
    "black": (30, 30, 32),
    "beige": (214, 196, 160),
    "brown": (120, 80, 50),
    "light brown": (176, 132, 88),
    "red": (178, 42, 42),
    "blue": (48, 84, 170),
    "light blue": (130, 170, 214),
    "green": (52, 130, 64),
    "dark green": (30, 80, 40),
    "yellow": (222, 190, 60),
    "orange": (222, 120, 40),
    "purple": (110, 60, 140),
    "pink": (220, 140, 160),
}

WOOD = ("brown", "light brown", "white", "black")
FABRIC = ("grey", "dark grey", "blue", "beige", "green", "red", "light blue", "yellow")
APPLIANCE = ("white", "grey", "black")
CERAMIC = ("white",)


@dataclass(frozen=True)
class FurnitureSpec:
    """One category.

    Attributes:
        category: the label (also the open-vocabulary text prompt).
        shape: mesh recipe name in :mod:`evaltool.scenes.generator.shapes`.
        width, depth, height: (min, max) metres.
        placement: placement kind (module docstring).
        colors: palette names the instances draw from.
        elevation: (min, max) metres of the bottom edge above the floor, for ``mounted``.
        square: width == depth (round or square objects).
    """

    category: str
    shape: str
    width: tuple[float, float]
    depth: tuple[float, float]
    height: tuple[float, float]
    placement: str
    colors: tuple[str, ...]
    elevation: tuple[float, float] = (0.0, 0.0)
    square: bool = False


def _s(category, shape, w, d, h, placement, colors, elevation=(0.0, 0.0), square=False) -> FurnitureSpec:
    return FurnitureSpec(category, shape, w, d, h, placement, colors, elevation, square)


CATALOGUE: dict[str, FurnitureSpec] = {
    s.category: s
    for s in [
        _s("couch", "sofa", (1.8, 2.3), (0.85, 1.0), (0.8, 0.95), "wall", FABRIC),
        _s("armchair", "sofa", (0.75, 0.95), (0.8, 0.95), (0.8, 1.0), "wall", FABRIC),
        _s("coffee table", "table", (0.9, 1.3), (0.5, 0.7), (0.4, 0.48), "centre", WOOD),
        _s("side table", "table", (0.4, 0.55), (0.4, 0.55), (0.5, 0.65), "corner", WOOD, square=True),
        _s("tv stand", "box", (1.2, 1.8), (0.4, 0.5), (0.45, 0.6), "wall", WOOD),
        _s("tv", "flat", (1.0, 1.45), (0.06, 0.1), (0.6, 0.85), "on:tv stand", ("black",)),
        _s("rug", "flat", (1.6, 2.4), (1.2, 1.8), (0.01, 0.015), "rug", FABRIC + ("orange", "purple")),
        _s("plant", "plant", (0.35, 0.6), (0.35, 0.6), (0.6, 1.4), "corner", ("green", "dark green"), square=True),
        _s("lamp", "lamp", (0.3, 0.45), (0.3, 0.45), (1.4, 1.7), "corner", ("white", "black", "yellow"), square=True),
        _s("shelf", "shelf", (0.8, 1.2), (0.3, 0.4), (1.5, 2.0), "wall", WOOD),
        _s("cabinet", "box", (0.8, 1.2), (0.35, 0.5), (0.9, 1.9), "wall", WOOD),
        _s("painting", "flat", (0.5, 1.2), (0.03, 0.04), (0.4, 0.9), "mounted", ("red", "blue", "yellow", "green", "orange", "purple"), (1.2, 1.5)),
        _s("mirror", "flat", (0.5, 0.8), (0.03, 0.04), (0.7, 1.0), "mounted", ("light blue",), (1.0, 1.2)),
        _s("clock", "flat", (0.3, 0.4), (0.04, 0.05), (0.3, 0.4), "mounted", ("white", "black"), (1.7, 1.9), square=False),
        _s("kitchen counter", "box", (1.8, 3.0), (0.6, 0.65), (0.88, 0.92), "wall", ("white", "grey", "light brown")),
        _s("refrigerator", "box", (0.6, 0.8), (0.65, 0.75), (1.7, 1.9), "wall", APPLIANCE),
        _s("oven", "box", (0.6, 0.6), (0.6, 0.62), (0.85, 0.9), "wall", APPLIANCE),
        _s("sink", "sink", (0.6, 0.9), (0.5, 0.6), (0.85, 0.9), "wall", CERAMIC),
        _s("stool", "stool", (0.35, 0.42), (0.35, 0.42), (0.6, 0.75), "front:kitchen counter", ("black", "brown", "red"), square=True),
        _s("dining table", "table", (1.4, 2.0), (0.8, 1.0), (0.74, 0.78), "centre", WOOD),
        _s("chair", "chair", (0.42, 0.5), (0.45, 0.55), (0.85, 1.0), "around:dining table", WOOD),
        _s("bed", "bed", (1.4, 1.8), (1.9, 2.1), (0.5, 0.6), "wall", ("white", "blue", "beige", "grey", "pink")),
        _s("nightstand", "box", (0.4, 0.55), (0.35, 0.45), (0.45, 0.6), "beside:bed", WOOD),
        _s("wardrobe", "box", (1.0, 2.0), (0.55, 0.65), (1.9, 2.2), "wall", WOOD),
        _s("dresser", "box", (0.8, 1.4), (0.45, 0.55), (0.75, 1.0), "wall", WOOD),
        _s("desk", "table", (1.0, 1.6), (0.6, 0.8), (0.72, 0.76), "wall", WOOD),
        _s("office chair", "chair", (0.55, 0.65), (0.55, 0.65), (0.9, 1.1), "front:desk", ("black", "grey", "blue")),
        _s("toilet", "toilet", (0.38, 0.45), (0.65, 0.75), (0.75, 0.85), "wall", CERAMIC),
        _s("bathtub", "tub", (1.6, 1.8), (0.7, 0.8), (0.55, 0.6), "wall", CERAMIC),
        _s("shower", "shower", (0.8, 1.0), (0.8, 1.0), (2.0, 2.1), "corner", ("light blue",), square=True),
        _s("washing machine", "box", (0.6, 0.6), (0.58, 0.62), (0.85, 0.88), "wall", APPLIANCE),
        _s("bench", "table", (1.0, 1.4), (0.35, 0.45), (0.42, 0.48), "wall", WOOD),
        _s("coat rack", "lamp", (0.4, 0.5), (0.4, 0.5), (1.7, 1.85), "corner", ("black", "brown"), square=True),
        _s("shoe rack", "shelf", (0.6, 1.0), (0.3, 0.35), (0.4, 0.6), "wall", WOOD),
        _s("trash can", "plant", (0.28, 0.35), (0.28, 0.35), (0.4, 0.6), "corner", ("grey", "black", "white"), square=True),
    ]
}

#: categories a label-confusion model may swap: shape and size overlap
LOOKALIKE_PAIRS: tuple[tuple[str, str], ...] = (
    ("couch", "armchair"),
    ("dining table", "desk"),
    ("shelf", "cabinet"),
    ("coffee table", "side table"),
    ("chair", "office chair"),
)

#: room type -> [(category, min count, max count)], placed in this order (parents before children)
ROOM_FURNITURE: dict[str, tuple[tuple[str, int, int], ...]] = {
    "living room": (
        ("rug", 0, 1), ("couch", 1, 1), ("armchair", 1, 2), ("coffee table", 1, 1), ("tv stand", 1, 1),
        ("tv", 1, 1), ("shelf", 0, 1), ("cabinet", 0, 1), ("side table", 0, 2), ("plant", 1, 2),
        ("lamp", 0, 1), ("painting", 1, 2), ("clock", 0, 1),
    ),
    "kitchen": (
        ("kitchen counter", 1, 2), ("refrigerator", 1, 1), ("oven", 1, 1), ("sink", 1, 1), ("stool", 0, 3),
        ("cabinet", 0, 1), ("dining table", 0, 1), ("chair", 0, 4), ("trash can", 0, 1), ("washing machine", 0, 1),
        ("clock", 0, 1), ("plant", 0, 1),
    ),
    "bedroom": (
        ("rug", 0, 1), ("bed", 1, 1), ("nightstand", 1, 2), ("wardrobe", 1, 1), ("dresser", 0, 1), ("desk", 0, 1),
        ("office chair", 0, 1), ("armchair", 0, 1), ("lamp", 0, 1), ("plant", 0, 1), ("painting", 0, 2),
        ("mirror", 0, 1),
    ),
    "bathroom": (
        ("toilet", 1, 1), ("sink", 1, 1), ("bathtub", 0, 1), ("shower", 0, 1), ("washing machine", 0, 1),
        ("cabinet", 0, 1), ("mirror", 1, 1), ("trash can", 0, 1),
    ),
    "hallway": (
        ("bench", 0, 1), ("shoe rack", 0, 1), ("coat rack", 0, 1), ("cabinet", 0, 1), ("shelf", 0, 1),
        ("plant", 0, 1), ("painting", 1, 2), ("mirror", 0, 1),
    ),
    "office": (
        ("desk", 1, 1), ("office chair", 1, 1), ("shelf", 1, 2), ("cabinet", 0, 1), ("armchair", 0, 1),
        ("lamp", 0, 1), ("plant", 0, 1), ("painting", 0, 1), ("trash can", 0, 1), ("clock", 0, 1),
    ),
    "dining room": (
        ("rug", 0, 1), ("dining table", 1, 1), ("chair", 4, 6), ("cabinet", 1, 1), ("shelf", 0, 1),
        ("plant", 0, 2), ("painting", 1, 2), ("lamp", 0, 1), ("clock", 0, 1),
    ),
}

#: room type -> (min, max) floor area (m^2) the layout aims for
ROOM_AREAS: dict[str, tuple[float, float]] = {
    "living room": (18.0, 26.0),
    "kitchen": (9.0, 14.0),
    "bedroom": (11.0, 16.0),
    "bathroom": (5.0, 7.5),
    "hallway": (5.0, 8.0),
    "office": (8.0, 11.0),
    "dining room": (10.0, 14.0),
}

#: floor colours per room type (names in COLORS)
FLOOR_COLORS: dict[str, str] = {
    "living room": "light brown",
    "kitchen": "grey",
    "bedroom": "beige",
    "bathroom": "white",
    "hallway": "light brown",
    "office": "brown",
    "dining room": "light brown",
}


def color_name(rgb) -> str:
    """The palette name nearest to an RGB colour."""
    names = list(COLORS)
    table = np.array([COLORS[n] for n in names], dtype=float)
    d = np.linalg.norm(table - np.asarray(rgb, dtype=float)[None, :], axis=1)
    return names[int(np.argmin(d))]
