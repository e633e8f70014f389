from types import SimpleNamespace

import numpy as np
import pytest

from evaltool.data.actions import Action
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError
from evaltool.geometry.astar import line_clear
from evaltool.geometry.config import FollowerConfig
from evaltool.geometry.follower import ARRIVED, STUCK, UNREACHABLE, PathFollower, plan_path
from evaltool.geometry.grid import GridFrame
from evaltool.geometry.obstacle_map import ObstacleMap
from tests.geometry.synthetic import two_rooms_with_door, walls_grid

FRAME = GridFrame.covering((-0.5, -0.5), (8.5, 4.5), 0.05)


def rooms_map(walls):
    hits = walls_grid(walls, FRAME)
    return ObstacleMap.from_grids(hits, np.ones(FRAME.shape, bool), FRAME)


def drive(omap, follower, pos, heading, max_steps=400, move=True):
    """A kinematic agent: FORWARD moves one step unless that crosses an obstacle cell; turns are exact."""
    cfg = follower.config
    path = [pos.copy()]
    for _ in range(max_steps):
        st = follower.step(omap, pos, heading)
        if st.action is None:
            return st, np.array(path)
        if st.action is Action.FORWARD and move:
            nxt = pos + cfg.forward_step * np.array([np.cos(heading), np.sin(heading)])
            a, b = omap.frame.to_cell(pos), omap.frame.to_cell(nxt)
            if line_clear(~omap.obstacles, a, b):
                pos = nxt
        elif st.action is Action.LEFT:
            heading += np.deg2rad(cfg.turn_angle_deg)
        elif st.action is Action.RIGHT:
            heading -= np.deg2rad(cfg.turn_angle_deg)
        path.append(pos.copy())
    pytest.fail("follower did not finish")


@pytest.mark.parametrize("turn_deg", [15.0, 30.0])  # R2R-CE and RxR-CE turns
def test_agent_reaches_the_other_room_through_the_door(turn_deg):
    m = rooms_map(two_rooms_with_door(door_y=(1.0, 2.0)))
    f = PathFollower(FollowerConfig.from_preset(SimpleNamespace(forward_step=0.25, turn_angle_deg=turn_deg)))
    start, goal = np.array([1.0, 3.0]), np.array([7.0, 3.0])
    assert f.start(m, start, goal).status == "moving"
    st, path = drive(m, f, start, 0.0)
    assert st.status == ARRIVED and np.hypot(*(path[-1] - goal)) <= f.config.arrival_radius
    crossing = path[(path[:, 0] > 3.9) & (path[:, 0] < 4.3)]
    assert len(crossing) and np.all((crossing[:, 1] > 1.0) & (crossing[:, 1] < 2.0))
    assert f.replans == 0


def test_replans_through_the_other_door_when_the_map_changes_under_the_path():
    walls = two_rooms_with_door(door_y=(1.0, 2.0)) + [(4.0, 2.0, 4.2, 2.5), (4.0, 3.4, 4.2, 4.0)]
    walls = [w for w in walls if w != (4.0, 2.0, 4.2, 4.0)]  # second door at y 2.5..3.4
    m = rooms_map(walls)
    f = PathFollower(FollowerConfig())
    start, goal = np.array([1.0, 3.0]), np.array([7.0, 3.0])
    f.start(m, start, goal)
    assert np.all(f.plan.plane[np.abs(f.plan.plane[:, 0] - 4.1) < 0.1][:, 1] > 2.5)  # takes the near door
    m.hits[walls_grid([(4.0, 2.4, 4.2, 3.5)], m.frame)] = 1  # the near door turns out shut
    m.version += 1
    st, path = drive(m, f, start, 0.0)
    assert st.status == ARRIVED and f.replans == 1
    crossing = path[(path[:, 0] > 3.9) & (path[:, 0] < 4.3)]
    assert np.all((crossing[:, 1] > 1.0) & (crossing[:, 1] < 2.0))


def test_gives_up_with_a_reason():
    m = rooms_map(two_rooms_with_door(door_y=(1.0, 2.0)))
    f = PathFollower()
    f.start(m, np.array([1.0, 3.0]), np.array([7.0, 3.0]))
    m.hits[walls_grid([(4.0, 0.9, 4.2, 2.1)], m.frame)] = 1
    m.version += 1
    st = f.step(m, np.array([1.0, 3.0]), 0.0)
    assert st.status == UNREACHABLE and "no path" in st.reason and f.reason == st.reason
    assert f.step(m, np.array([1.0, 3.0]), 0.0).status == UNREACHABLE  # stays finished
    plan = plan_path(m, (1.0, 3.0), (4.1, 3.0), snap_radius=0.05)  # goal inside the wall
    assert not plan.ok and "goal cell" in plan.reason
    g = PathFollower(FollowerConfig(stuck_limit=3))
    g.start(rooms_map(two_rooms_with_door()), np.array([1.0, 3.0]), np.array([3.0, 3.0]))
    st, _ = drive(m, g, np.array([1.0, 3.0]), 0.0, move=False)
    assert st.status == STUCK and "3 forward actions" in st.reason


def test_goto_waypoints_are_clear_straight_segments():
    m = rooms_map(two_rooms_with_door(door_y=(1.0, 2.0)))
    f = PathFollower()
    f.start(m, np.array([1.0, 3.0]), np.array([7.0, 3.0]))
    wp = f.goto_waypoints(m)
    assert wp.shape[1] == 3 and 2 <= len(wp) <= 6 and np.allclose(wp[:, 1], 0.0)
    plane = habitat_to_plane(wp)
    assert np.allclose(plane[-1], [7.0, 3.0]) and np.hypot(*(plane[0] - [1.0, 3.0])) < 0.05
    cells = m.frame.to_cell(plane)
    assert all(line_clear(m.navigable, a, b) for a, b in zip(cells[:-1], cells[1:], strict=True))


def test_config_from_a_preset_object():
    cfg = FollowerConfig.from_preset(SimpleNamespace(forward_step=0.5, turn_angle_deg=30.0), lookahead=1.0)
    assert (cfg.forward_step, cfg.turn_angle_deg, cfg.lookahead) == (0.5, 30.0, 1.0)
    with pytest.raises(ConfigError, match="turn_angle_deg"):
        FollowerConfig.from_preset(SimpleNamespace(forward_step=0.5))
