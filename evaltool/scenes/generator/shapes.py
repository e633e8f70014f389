"""Mesh recipes of furniture, and the builder that collects triangles with per-face object ids.

A recipe turns (width, depth, height) into primitives in the object's local frame: x along the
width, y up from the floor (0), z from front (-depth/2) to back (+depth/2); the front faces -z, the
way a Habitat heading of 0 faces -Z. Every recipe stays inside its width x depth footprint.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from evaltool.registry import Registry

#: a primitive: (kind "box" | "cyl" | "sphere", centre (3,), size (3,)) in the local frame
Primitive = tuple[str, tuple[float, float, float], tuple[float, float, float]]
Recipe = Callable[[float, float, float], list[Primitive]]
SHAPES: Registry[Recipe] = Registry("furniture shape")


def _templates() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Unit primitives centred on the origin, 1 m across (cylinders along y)."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    cyl = trimesh.creation.cylinder(radius=0.5, height=1.0, sections=12)
    cyl_v = np.asarray(cyl.vertices)[:, [0, 2, 1]] * np.array([1.0, 1.0, -1.0])  # z axis -> y axis
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.5)
    return {
        "box": (np.asarray(box.vertices, dtype=float), np.asarray(box.faces, dtype=np.int64)),
        "cyl": (cyl_v, np.asarray(cyl.faces, dtype=np.int64)),
        "sphere": (np.asarray(sphere.vertices, dtype=float), np.asarray(sphere.faces, dtype=np.int64)),
    }


def rotation_y(theta: float) -> np.ndarray:
    """Rotation about +Y by ``theta`` (the Habitat heading rotation)."""
    c, s = float(np.cos(theta)), float(np.sin(theta))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class MeshBuilder:
    """Accumulates triangles; ``build()`` returns vertices, faces, face object ids, vertex colours."""

    def __init__(self) -> None:
        self._templates = _templates()
        self._v: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._ids: list[np.ndarray] = []
        self._c: list[np.ndarray] = []
        self._n = 0

    def add(self, kind: str, center, size, *, rotation=None, object_id: int, color) -> None:
        tv, tf = self._templates[kind]
        v = tv * np.asarray(size, dtype=float)
        if rotation is not None:
            v = v @ np.asarray(rotation).T
        v = v + np.asarray(center, dtype=float)
        self._v.append(v)
        self._f.append(tf + self._n)
        self._ids.append(np.full(len(tf), object_id, dtype=np.int32))
        self._c.append(np.tile(np.asarray(color, dtype=np.uint8), (len(v), 1)))
        self._n += len(v)

    def add_object(self, prims: list[Primitive], *, position, theta: float, object_id: int, color) -> None:
        """Place a recipe's primitives at ``position`` (base centre, Habitat) with heading ``theta``."""
        R = rotation_y(theta)
        for kind, c, s in prims:
            self.add(kind, R @ np.asarray(c) + np.asarray(position, dtype=float), s, rotation=R, object_id=object_id, color=color)

    def build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (
            np.concatenate(self._v),
            np.concatenate(self._f),
            np.concatenate(self._ids),
            np.concatenate(self._c),
        )


def local_bounds(prims: list[Primitive]) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of a recipe's primitives in the local frame."""
    c = np.array([p[1] for p in prims])
    s = np.array([p[2] for p in prims])
    return (c - s / 2).min(axis=0), (c + s / 2).max(axis=0)


@SHAPES.register("box")
def box(w, d, h):
    return [("box", (0, h / 2, 0), (w, h, d))]


@SHAPES.register("flat")
def flat(w, d, h):
    return box(w, d, h)


def _legs(w, d, leg, top) -> list[Primitive]:
    """Four square legs of side ``leg`` from the floor to height ``top``, inset at the corners."""
    return [
        ("box", (sx * (w / 2 - leg), top / 2, sz * (d / 2 - leg)), (leg, top, leg)) for sx in (-1, 1) for sz in (-1, 1)
    ]


@SHAPES.register("table")
def table(w, d, h):
    t = 0.04
    return [("box", (0, h - t / 2, 0), (w, t, d)), *_legs(w, d, 0.05, h - t)]


@SHAPES.register("sofa")
def sofa(w, d, h):
    seat_h, back, arm = 0.45 * h, 0.2, min(0.18, 0.2 * w)
    return [
        ("box", (0, seat_h / 2, -back / 2), (w - 2 * arm, seat_h, d - back)),
        ("box", (0, h / 2, d / 2 - back / 2), (w, h, back)),
        ("box", (-(w / 2 - arm / 2), 0.33 * h, -back / 2), (arm, 0.66 * h, d - back)),
        ("box", (w / 2 - arm / 2, 0.33 * h, -back / 2), (arm, 0.66 * h, d - back)),
    ]


@SHAPES.register("chair")
def chair(w, d, h):
    seat, t = 0.46, 0.04
    return [("box", (0, seat - t / 2, 0), (w, t, d)), ("box", (0, (seat + h) / 2, d / 2 - t / 2), (w, h - seat, t)),
            *_legs(w, d, 0.04, seat - t)]


@SHAPES.register("stool")
def stool(w, d, h):
    return [("cyl", (0, 0.015, 0), (w * 0.8, 0.03, w * 0.8)), ("cyl", (0, h / 2, 0), (0.06, h, 0.06)), ("cyl", (0, h - 0.03, 0), (w, 0.06, w))]


@SHAPES.register("bed")
def bed(w, d, h):
    head = 0.06
    return [
        ("box", (0, 0.15, 0), (w, 0.3, d)),
        ("box", (0, (0.3 + h) / 2, -head / 2), (w - 0.06, h - 0.3, d - head - 0.04)),
        ("box", (0, 0.5, d / 2 - head / 2), (w, 1.0, head)),
    ]


@SHAPES.register("shelf")
def shelf(w, d, h):
    t = 0.03
    prims = [
        ("box", (-(w / 2 - t / 2), h / 2, 0), (t, h, d)),
        ("box", (w / 2 - t / 2, h / 2, 0), (t, h, d)),
        ("box", (0, h / 2, d / 2 - 0.01), (w - 2 * t, h, 0.02)),
    ]
    for y in np.linspace(t / 2, h - t / 2, 5):
        prims.append(("box", (0, float(y), 0), (w - 2 * t, t, d)))
    return prims


@SHAPES.register("lamp")
def lamp(w, d, h):
    shade = 0.3
    return [
        ("cyl", (0, 0.015, 0), (w * 0.8, 0.03, w * 0.8)),
        ("cyl", (0, (h - shade) / 2, 0), (0.04, h - shade, 0.04)),
        ("cyl", (0, h - shade / 2, 0), (w, shade, w)),
    ]


@SHAPES.register("plant")
def plant(w, d, h):
    pot = 0.35 * h
    return [("cyl", (0, pot / 2, 0), (0.7 * w, pot, 0.7 * w)), ("sphere", (0, pot + (h - pot) / 2, 0), (w, h - pot, w))]


@SHAPES.register("sink")
def sink(w, d, h):
    return [("box", (0, (h - 0.06) / 2, 0), (w, h - 0.06, d)), ("box", (0, h - 0.03, 0), (0.7 * w, 0.06, 0.7 * d))]


@SHAPES.register("toilet")
def toilet(w, d, h):
    tank = 0.2
    return [("box", (0, 0.21, -tank / 2), (w * 0.9, 0.42, d - tank)), ("box", (0, h / 2, d / 2 - tank / 2), (w, h, tank))]


@SHAPES.register("tub")
def tub(w, d, h):
    t = 0.08
    return [
        ("box", (0, 0.05, 0), (w, 0.1, d)),
        ("box", (0, h / 2, -(d / 2 - t / 2)), (w, h, t)),
        ("box", (0, h / 2, d / 2 - t / 2), (w, h, t)),
        ("box", (-(w / 2 - t / 2), h / 2, 0), (t, h, d - 2 * t)),
        ("box", (w / 2 - t / 2, h / 2, 0), (t, h, d - 2 * t)),
    ]


@SHAPES.register("shower")
def shower(w, d, h):
    return [
        ("box", (0, 0.04, 0), (w, 0.08, d)),
        ("box", (-w / 4, h / 2, -(d / 2 - 0.01)), (w / 2, h, 0.02)),
        ("box", (w / 2 - 0.01, h / 2, 0), (0.02, h, d)),
    ]
