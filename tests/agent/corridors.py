"""Two small scenes for the language-rules closed-loop tests (trimesh boxes, Habitat frame, y up).

Heading 0 faces -Z; its left is -X. ``corridor``: a 2 m wide hallway from z = +1 to z = -12 with a
plant near its far end. ``t_junction``: a stem (|x| <= 1, z from +1 to -4) meeting a crossbar (|x| <= 6,
z from -4 to -6.5); a couch on the far wall of the junction, one lamp at each end of the crossbar.
"""

from __future__ import annotations

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.pose import heading_to_quaternion
from evaltool.scenes.scene import NO_OBJECT
from tests.sim.factories import box, scene_from_parts

H, T = 2.5, 0.1


def _slab(x0, x1, z0, z1):
    cx, cz, sx, sz = (x0 + x1) / 2, (z0 + z1) / 2, x1 - x0, z1 - z0
    return [(box([cx, -T / 2, cz], [sx, T, sz]), NO_OBJECT, "floor"), (box([cx, H + T / 2, cz], [sx, T, sz]), NO_OBJECT, "ceiling")]


def _wall(x0, x1, z0, z1):
    return (box([(x0 + x1) / 2, H / 2, (z0 + z1) / 2], [max(x1 - x0, T), H, max(z1 - z0, T)]), NO_OBJECT, "wall")


def _obj(oid, category, centre, extents):
    return (box(centre, extents), oid, category)


def corridor():
    parts = _slab(-1.2, 1.2, -12.2, 1.2) + [
        _wall(-1.1, -1.0, -12.0, 1.0), _wall(1.0, 1.1, -12.0, 1.0), _wall(-1.0, 1.0, 1.0, 1.1), _wall(-1.0, 1.0, -12.1, -12.0),
        _obj(1, "plant", [0.4, 0.5, -10.0], [0.5, 1.0, 0.5]),
    ]
    return scene_from_parts(parts, scene_id="test/corridor")


def t_junction():
    parts = _slab(-6.2, 6.2, -6.7, 1.2) + [
        _wall(-1.1, -1.0, -4.0, 1.0), _wall(1.0, 1.1, -4.0, 1.0), _wall(-1.0, 1.0, 1.0, 1.1),  # stem
        _wall(-6.0, -1.0, -4.1, -4.0), _wall(1.0, 6.0, -4.1, -4.0),  # crossbar's near side
        _wall(-6.0, 6.0, -6.6, -6.5), _wall(-6.1, -6.0, -6.5, -4.0), _wall(6.0, 6.1, -6.5, -4.0),
        _obj(1, "couch", [0.0, 0.4, -6.1], [1.8, 0.8, 0.7]),
        _obj(2, "lamp", [-5.5, 0.8, -5.8], [0.4, 1.6, 0.4]),
        _obj(3, "lamp", [5.5, 0.8, -5.8], [0.4, 1.6, 0.4]),
    ]
    return scene_from_parts(parts, scene_id="test/t-junction")


def episode(scene_id: str, text: str, goal, episode_id: str = "1", start=(0.0, 0.0, 0.0)) -> Episode:
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    return Episode(episode_id=episode_id, scene_id=scene_id, start_position=start, start_rotation=heading_to_quaternion(0.0),
                   goals=(Goal(goal, 3.0),), instruction=Instruction(text), reference_path=np.stack([start, goal]))
