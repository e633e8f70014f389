import math

import numpy as np
import pytest

from evaltool.data.pose import plane_to_habitat
from evaltool.errors import SimulationError
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.geodesic import distance_field, distances_to_goal, geodesic_distance, shortest_path
from evaltool.sim.navigable import NavigableConfig, compute_navigable_map
from tests.sim.factories import box, box_room, room_parts, scene_from_parts

ROOM = dict(size_x=6.02, size_z=8.02, thickness=0.12)
RHO = 0.05


@pytest.fixture(scope="module")
def open_room():
    return compute_navigable_map(box_room(**ROOM))


@pytest.fixture(scope="module")
def wall_room():
    # a 4 cm wall across the room at z = 0.005 (plane X2 in [-0.025, 0.015]: one cell column), from
    # the x = -3.01 wall to x = 1.01 (plane Y2 = -x from -1.01): the gap is at x in [1.01, 3.01]
    wall = box([-1.0, 1.25, 0.005], [4.02, 2.5, 0.04])
    return compute_navigable_map(scene_from_parts(room_parts(**ROOM) + [(wall, NO_OBJECT, "wall")]))


def _centre(navmap, plane_xy):
    """Habitat point at the centre of the cell holding the plane point."""
    cell = navmap.frame.to_cell(np.asarray(plane_xy, dtype=float))
    return plane_to_habitat(navmap.frame.to_plane(cell), navmap.floor_height)


def test_diagonal_neighbour_costs_sqrt2_cells(open_room):
    a = _centre(open_room, [0.0, 0.0])
    b = a + np.array([-RHO, 0.0, -RHO])  # one cell up in both plane axes
    assert geodesic_distance(open_room, a, b) == pytest.approx(math.sqrt(2) * RHO, abs=1e-9)
    c = a + np.array([0.0, 0.0, -RHO])
    assert geodesic_distance(open_room, a, c) == pytest.approx(RHO, abs=1e-9)
    knight = a + np.array([-RHO, 0.0, -2 * RHO])
    assert geodesic_distance(open_room, a, knight) == pytest.approx(math.sqrt(5) * RHO, abs=1e-9)
    eight = compute_navigable_map(box_room(**ROOM), config=NavigableConfig(connectivity=8))
    assert geodesic_distance(eight, a, knight) == pytest.approx((1 + math.sqrt(2)) * RHO, abs=1e-9)


def test_open_space_is_close_to_the_straight_line(open_room):
    a, b = np.array([-2.3, 0.0, -3.1]), np.array([1.7, 0.0, 2.9])
    straight = float(np.hypot(4.0, 6.0))
    d = geodesic_distance(open_room, a, b)
    # 16-neighbour grid: at most 2.8 % long, plus the goal's leg to its cell centre (< 0.036 m)
    assert straight - 1e-9 <= d <= straight * 1.028 + 0.036


def test_detour_around_a_wall_equals_the_hand_computed_one(wall_room):
    # The wall end's cell is at plane (-0.005, -1.005); inflation blocks the cells within 2 cells,
    # so the nearest free cell under the end is 3 rows lower, at Y2 = -1.155, and the 45-degree
    # lines from it stay free. Start and goal sit 1.5 m up those lines on either side of the wall:
    # the detour is 2 * 1.5 * sqrt(2) m; the straight line through the wall would be 3 m.
    s = _centre(wall_room, [-0.005 + 1.5, -1.155 + 1.5])
    g = _centre(wall_room, [-0.005 - 1.5, -1.155 + 1.5])
    assert wall_room.is_navigable(np.stack([s, g])).all()
    expected = 2 * 1.5 * math.sqrt(2)
    assert geodesic_distance(wall_room, s, g) == pytest.approx(expected, abs=RHO)
    path = shortest_path(wall_room, s, g)
    assert np.allclose(path[0], s) and np.allclose(path[-1], g)
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length == pytest.approx(geodesic_distance(wall_room, s, g), abs=1e-9)
    assert wall_room.is_navigable(path).all()
    assert path[:, 0].max() > 1.01  # it passes beyond the wall end (Habitat x = 1.01)


def test_unreachable_is_inf_and_shortest_path_raises():
    split = box([0.0, 1.25, 0.0], [6.02, 2.5, 0.2])
    navmap = compute_navigable_map(
        scene_from_parts(room_parts(**ROOM) + [(split, NO_OBJECT, "wall")]), connected=False
    )
    a, b = np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, 2.0])
    assert geodesic_distance(navmap, a, b) == math.inf
    field = distance_field(navmap, b)
    assert np.isinf(field[~navmap.grid]).all()
    assert np.isfinite(field).sum() == navmap.component_map(b).grid.sum()
    with pytest.raises(SimulationError, match="unreachable"):
        shortest_path(navmap, a, b)


def test_fields_are_cached_per_goal_cell_and_points_vectorize(open_room):
    g = np.array([1.0, 0.0, 1.0])
    f1 = distance_field(open_room, g)
    assert distance_field(open_room, g + np.array([0.001, 0.0, 0.001])) is f1
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, -1.0], [50.0, 0.0, 0.0]])
    d = distances_to_goal(open_room, pts, g)
    assert d.shape == (3,)
    assert d[0] == pytest.approx(math.sqrt(2), abs=0.05)
    assert np.isfinite(d[2])  # off the map: snapped to the nearest navigable cell, leg added
    assert d[2] > 47.0
