import math

import numpy as np

from evaltool.geometry.astar import astar, line_clear, nearest_cell, path_length_cells, simplify_path


def test_open_grid_path_is_optimal_octile():
    free = np.ones((30, 40), bool)
    path = astar(free, (2, 3), (20, 35))
    dr, dc = 18, 32
    assert tuple(path[0]) == (2, 3) and tuple(path[-1]) == (20, 35)
    assert math.isclose(path_length_cells(path), dr * math.sqrt(2) + (dc - dr))
    assert np.abs(np.diff(path, axis=0)).max() == 1


def room_with_door():
    """Two rooms split by a wall at column 20 with a door at rows 12..15."""
    free = np.ones((30, 41), bool)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    free[:, 20] = False
    free[12:16, 20] = True
    return free


def test_path_goes_through_the_door():
    free = room_with_door()
    path = astar(free, (3, 5), (26, 35))
    crossing = path[path[:, 1] == 20]
    assert len(crossing) >= 1 and np.all((crossing[:, 0] >= 12) & (crossing[:, 0] <= 15))
    assert free[path[:, 0], path[:, 1]].all()


def test_unreachable_and_blocked_ends():
    free = room_with_door()
    free[12:16, 20] = False  # door shut
    assert astar(free, (3, 5), (26, 35)) is None
    assert astar(free, (0, 0), (3, 5)) is None  # start in a wall
    assert len(astar(free, (3, 5), (3, 5))) == 1


def test_no_corner_cutting():
    free = np.ones((3, 3), bool)
    free[0, 1] = free[1, 0] = False  # the diagonal (0,0)->(1,1) squeezes between two walls
    assert astar(free, (0, 0), (1, 1)) is None


def test_nearest_cell_and_simplify():
    mask = np.zeros((10, 10), bool)
    mask[7, 8] = True
    assert nearest_cell(mask, (2, 2)) == (7, 8)
    assert nearest_cell(mask, (2, 2), max_cells=5) is None
    free = room_with_door()
    path = astar(free, (3, 5), (26, 35))
    wp = simplify_path(free, path)
    assert len(wp) < len(path) and tuple(wp[0]) == (3, 5) and tuple(wp[-1]) == (26, 35)
    assert all(line_clear(free, a, b) for a, b in zip(wp[:-1], wp[1:], strict=True))
