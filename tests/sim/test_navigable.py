from dataclasses import replace

import numpy as np
import pytest

from evaltool.data.pose import habitat_to_plane
from evaltool.errors import SceneError, SimulationError
from evaltool.scenes.scene import NO_OBJECT
from evaltool.sim.navigable import compute_navigable_map
from tests.sim.factories import box, box_room, room_parts, scene_from_parts

# walls of 0.12 m so no wall face lies on a cell boundary of the 5 cm grid (origin = bounds - 1 cell)
ROOM = dict(size_x=6.02, size_z=8.02, thickness=0.12)


def _expected_cells(frame, axis, lo_face, hi_face, k=2):
    """Cells along one plane axis between the wall cells holding the two inner faces, minus k per side."""
    lo = frame.to_cell(np.array([lo_face, lo_face]))[1 - axis]
    hi = frame.to_cell(np.array([hi_face, hi_face]))[1 - axis]
    return (hi - lo - 1) - 2 * k


def test_box_room_area_is_the_floor_minus_the_inflated_walls():
    navmap = compute_navigable_map(box_room(**ROOM), agent_radius=0.1, agent_height=1.5, resolution=0.05)
    f = navmap.frame
    cols = _expected_cells(f, 0, -4.01, 4.01)  # X2 = -z in [-4.01, 4.01]
    rows = _expected_cells(f, 1, -3.01, 3.01)  # Y2 = -x in [-3.01, 3.01]
    assert navmap.grid.sum() == rows * cols
    assert navmap.area == pytest.approx(rows * cols * 0.0025)
    assert navmap.floor_height == 0.0
    assert navmap.is_navigable(np.array([[0.0, 0.0, 0.0], [2.95, 0.0, 0.0], [9.0, 0.0, 0.0]])).tolist() == [
        True, False, False,
    ]


def test_furniture_blocks_but_low_clutter_and_high_shelves_do_not():
    parts = room_parts(**ROOM) + [
        (box([1.0, 0.4, 1.0], [1.0, 0.8, 1.0]), 1, "table"),  # blocks
        (box([-1.5, 0.04, -1.5], [1.0, 0.08, 1.0]), 2, "rug"),  # below the 0.1 m step
        (box([-1.5, 1.8, 2.0], [1.0, 0.1, 1.0]), 3, "shelf"),  # above the 1.5 m agent
    ]
    navmap = compute_navigable_map(scene_from_parts(parts))
    nav = navmap.is_navigable(np.array([[1.0, 0, 1.0], [1.0, 0, 1.62], [1.0, 0, 1.72], [-1.5, 0, -1.5], [-1.5, 0, 2.0]]))
    # 1.62: 0.12 m from the table side (inside the 2-cell inflation); 1.72: clear of it
    assert nav.tolist() == [False, False, True, True, True]


def test_snap_returns_the_nearest_navigable_cell_centre():
    navmap = compute_navigable_map(box_room(**ROOM))
    p = navmap.snap(np.array([2.99, 0.7, 0.0]))
    assert navmap.is_navigable(p)
    assert p[1] == 0.0
    assert abs(habitat_to_plane(p)[1] - (-2.99)) < 0.15 + 0.05


def test_start_selects_its_component_and_outside_start_raises():
    parts = room_parts(**ROOM) + [(box([0.0, 1.25, 0.0], [6.02, 2.5, 0.2]), NO_OBJECT, "wall")]  # splits the room
    scene = scene_from_parts(parts)
    north = compute_navigable_map(scene, start=np.array([0.0, 0.0, -2.0]))
    south = compute_navigable_map(scene, start=np.array([0.0, 0.0, 2.0]))
    assert not (north.grid & south.grid).any()
    assert north.is_navigable(np.array([0.0, 0.0, -2.0])) and not north.is_navigable(np.array([0.0, 0.0, 2.0]))
    both = compute_navigable_map(scene, connected=False)
    assert both.grid.sum() == north.grid.sum() + south.grid.sum()
    with pytest.raises(SimulationError, match=r"start \[0.0, 0.0, 0.0\] is outside navigable space"):
        compute_navigable_map(scene, start=np.array([0.0, 0.0, 0.0]))
    with pytest.raises(SimulationError, match="outside navigable space"):
        compute_navigable_map(scene, start=np.array([50.0, 0.0, 0.0]))


def test_second_floor_is_chosen_from_the_start_height():
    lower = room_parts(**ROOM)
    upper = [(box([0.0, 3.0 - 0.05, 0.0], [2.0, 0.1, 2.0]), NO_OBJECT, "landing")]
    scene = scene_from_parts(lower + upper, floor_heights=(0.0, 3.0))
    up = compute_navigable_map(scene, start=np.array([0.0, 3.0, 0.0]))
    assert up.floor_height == 3.0
    assert 1.5 < up.area < 4.0  # the 2 x 2 m landing, eroded
    assert compute_navigable_map(scene, start=np.array([2.0, 0.0, 2.0])).floor_height == 0.0


def test_mesh_without_floor_is_a_clear_error():
    walls = room_parts(**ROOM)[2:]
    with pytest.raises(SceneError, match="test/box: no floor surface found at floor level y=0.000"):
        compute_navigable_map(scene_from_parts(walls))
    with pytest.raises(SceneError, match="no floor levels"):
        compute_navigable_map(replace(box_room(), floor_heights=()))


def test_nan_and_degenerate_triangles_are_clear_errors():
    scene = box_room()
    v = scene.vertices.copy()
    v[3] = np.nan
    with pytest.raises(SceneError, match="test/box: 1 of .* vertices are NaN or infinite"):
        compute_navigable_map(replace(scene, vertices=v))
    f = scene.faces.copy()
    f[:10, 1] = f[:10, 0]  # 10 of 72 faces collapse to a line
    with pytest.raises(SceneError, match="triangles are degenerate"):
        compute_navigable_map(replace(scene, faces=f))


def test_van_gogh_room_has_a_real_navigable_region(shared_data):
    from tests.sim.factories import load_van_gogh

    scene = load_van_gogh(shared_data)
    navmap = compute_navigable_map(scene)
    # habitat-sim's own top-down navigability map of this room has 759 free cells at 0.1 m (7.59 m^2)
    habitat = np.load(shared_data / "maps" / "van-gogh-room_topdown_binary.npy")
    assert habitat.sum() == 759
    assert navmap.area == pytest.approx(7.59, rel=0.1)
    assert navmap.all_components.sum() >= navmap.grid.sum() > 0
