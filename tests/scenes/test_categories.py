"""The category mapping table and the category -> object ids lookup."""

from __future__ import annotations

import numpy as np

from evaltool.scenes.categories import CATEGORY_MAP, canonical_category, is_structure, normalise_category
from evaltool.scenes.generator.catalogue import CATALOGUE
from evaltool.scenes.lookup import category_object_ids, objects_by_category, relevant_ids
from evaltool.scenes.scene import Scene, SceneObject


def test_normalise_and_map():
    assert normalise_category("Kitchen#Counter") == "kitchen counter"
    assert canonical_category("tv_monitor") == "tv" and canonical_category("chest_of_drawers") == "dresser"
    assert canonical_category("sofa") == "couch" and canonical_category("night#stand") == "nightstand"
    assert canonical_category("gym_equipment") == "gym equipment"  # unmapped: passes through, normalised
    assert canonical_category("Fireplace") == "fireplace"
    assert is_structure("wall") and is_structure("unlabeled") and not is_structure("chair")


def test_every_target_is_a_generator_category():
    # the table maps onto the vocabulary the instruction manager and segmenters know from the benchmarks
    assert set(CATEGORY_MAP.values()) <= set(CATALOGUE)


def _scene() -> Scene:
    objs = {i: SceneObject(i, c, np.zeros(3), np.ones(3)) for i, c in
            [(3, "chair"), (5, "couch"), (7, "chair"), (9, "kitchen counter")]}
    return Scene("s", np.zeros((3, 3)), np.zeros((1, 3), dtype=np.int64), np.zeros(1, dtype=np.int32), objs, (0.0,))


def test_lookup_by_category():
    s = _scene()
    assert objects_by_category(s) == {"chair": (3, 7), "couch": (5,), "kitchen counter": (9,)}
    got = category_object_ids(s, ["chairs", "sofa", "Kitchen counter", "lamp"])
    assert got == {"chairs": (3, 7), "sofa": (5,), "Kitchen counter": (9,), "lamp": ()}
    assert relevant_ids(s, ["sofa", "chair"]) == frozenset({3, 5, 7})
