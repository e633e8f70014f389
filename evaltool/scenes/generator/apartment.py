"""The procedural apartment generator: seed -> Scene (deterministic: same seed, same bytes).

Layout (:mod:`.layout`), structure (:mod:`.structure`), furniture (:mod:`.placement` with the
:mod:`.catalogue`), mesh (:mod:`.shapes`). Two random streams are spawned from the seed, one for the
floor plan and one for the furniture, so a furniture change leaves floor plans alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from evaltool.data.pose import plane_to_habitat
from evaltool.scenes.generator.catalogue import COLORS, FLOOR_COLORS, ROOM_FURNITURE
from evaltool.scenes.generator.layout import Layout, LayoutConfig, layout_apartment
from evaltool.scenes.generator.placement import Placed, PlacementConfig, RoomPlacer
from evaltool.scenes.generator.shapes import SHAPES, MeshBuilder, local_bounds, rotation_y
from evaltool.scenes.generator.structure import StructureBox, build_structure
from evaltool.scenes.scene import NO_OBJECT, Scene, SceneObject

#: bump whenever a change alters generated scenes for a given seed (it keys the dataset cache)
GENERATOR_VERSION = "1.0.0"

WALL_COLOR = (226, 222, 212)
CEILING_COLOR = (245, 245, 242)


@dataclass(frozen=True)
class GeneratorConfig:
    """Apartment generation.

    Attributes:
        layout: floor-plan parameters (room count, door widths, ...).
        placement: furniture placement parameters.
        wall_thickness: wall thickness (m).
        wall_height: wall height = ceiling height (m).
        door_height: height (m) of door openings (a lintel fills the rest).
        floor_thickness: floor and ceiling slab thickness (m).
        ceiling: add a ceiling slab (renders look indoor; top-down views need it off).
    """

    layout: LayoutConfig = field(default_factory=LayoutConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    wall_thickness: float = 0.1
    wall_height: float = 2.5
    door_height: float = 2.1
    floor_thickness: float = 0.05
    ceiling: bool = True


@dataclass(frozen=True)
class GeneratedApartment:
    """A generated scene with the plan it came from (for tests, instructions and docs)."""

    scene: Scene
    layout: Layout
    structure: tuple[StructureBox, ...]
    furniture: tuple[Placed, ...]
    seed: int


def _plane_box_to_habitat(rect, y0, y1) -> tuple[np.ndarray, np.ndarray]:
    """Centre and (x, y, z) extents of a plane box: X2 = -z, Y2 = -x."""
    u0, v0, u1, v1 = rect
    center = plane_to_habitat([(u0 + u1) / 2, (v0 + v1) / 2], (y0 + y1) / 2)
    return center, np.array([v1 - v0, y1 - y0, u1 - u0])


def generate_apartment(seed: int, *, scene_id: str | None = None, config: GeneratorConfig | None = None) -> GeneratedApartment:
    """Generate the apartment of ``seed``."""
    cfg = config or GeneratorConfig()
    layout_ss, furniture_ss = np.random.SeedSequence([int(seed), 0x5CE7E5]).spawn(2)
    layout = layout_apartment(np.random.default_rng(layout_ss), cfg.layout)
    structure = build_structure(
        layout,
        thickness=cfg.wall_thickness,
        height=cfg.wall_height,
        door_height=cfg.door_height,
        floor_thickness=cfg.floor_thickness,
        ceiling=cfg.ceiling,
    )
    rng = np.random.default_rng(furniture_ss)
    placement = PlacementConfig(**{**cfg.placement.__dict__, "wall_thickness": cfg.wall_thickness, "wall_height": cfg.wall_height})
    furniture: list[Placed] = []
    for room in layout.rooms:
        placer = RoomPlacer(rng, room, list(layout.doors), placement)
        for category, lo, hi in ROOM_FURNITURE[room.type]:
            for _ in range(int(rng.integers(lo, hi + 1))):
                placer.place(category)
        furniture.extend(placer.placed)

    builder = MeshBuilder()
    for box in structure:
        center, extents = _plane_box_to_habitat(box.rect, box.y0, box.y1)
        if box.kind == "floor":
            room_type = layout.room(box.room).type
            color = COLORS[FLOOR_COLORS[room_type]]
        else:
            color = CEILING_COLOR if box.kind == "ceiling" else WALL_COLOR
        builder.add("box", center, extents, object_id=NO_OBJECT, color=color)
    objects: dict[int, SceneObject] = {}
    for oid, p in enumerate(furniture):
        w, d, h = p.size
        prims = SHAPES.get(p.spec.shape)(w, d, h)
        base = plane_to_habitat([p.u, p.v], p.elevation)
        builder.add_object(prims, position=base, theta=p.theta, object_id=oid, color=p.color)
        lo, hi = local_bounds(prims)
        R = rotation_y(p.theta)
        objects[oid] = SceneObject(
            object_id=oid,
            category=p.category,
            center=np.round(base + R @ ((lo + hi) / 2), 6),
            extents=np.round(hi - lo, 6),
            rotation=np.round(R, 12),
            color=np.array(p.color, dtype=np.uint8),
            room=p.room,
        )
    vertices, faces, ids, colors = builder.build()
    rooms = {r.name: np.array([[r.rect[0], r.rect[1]], [r.rect[2], r.rect[3]]]) for r in layout.rooms}
    scene = Scene(
        scene_id=scene_id or f"gen/scene_{int(seed):05d}.glb",
        vertices=np.round(vertices, 6),
        faces=faces,
        face_object_ids=ids,
        objects=objects,
        floor_heights=(0.0,),
        vertex_colors=colors,
        source=None,
        rooms=rooms,
    )
    return GeneratedApartment(scene, layout, tuple(structure), tuple(furniture), int(seed))


def generate_scene(seed: int, *, scene_id: str | None = None, config: GeneratorConfig | None = None) -> Scene:
    """The Scene of ``seed`` (see :func:`generate_apartment`)."""
    return generate_apartment(seed, scene_id=scene_id, config=config).scene
