import numpy as np
import pytest

from evaltool.errors import RegistryError
from evaltool.geometry.egocentric import (
    BEV_VIEWS,
    BEVTransform,
    ego_to_pixel,
    from_egocentric,
    make_view,
    pixel_to_ego,
    to_egocentric,
)
from evaltool.geometry.grid import GridFrame

RHO = 0.05
U0 = V0 = 100.0


@pytest.mark.parametrize("theta", [0.0, 0.4, np.pi / 2, -2.5, np.pi])
def test_one_metre_ahead_is_straight_up_and_one_metre_left_is_image_left(theta):
    p_t = np.array([3.0, -2.0])
    ahead = p_t + np.array([np.cos(theta), np.sin(theta)])
    left = p_t + np.array([np.cos(theta + np.pi / 2), np.sin(theta + np.pi / 2)])
    assert np.allclose(to_egocentric(ahead, p_t, theta), [1.0, 0.0])
    assert np.allclose(to_egocentric(left, p_t, theta), [0.0, 1.0])
    assert np.allclose(ego_to_pixel(to_egocentric(ahead, p_t, theta), RHO, U0, V0), [U0, V0 - 20.0])
    assert np.allclose(ego_to_pixel(to_egocentric(left, p_t, theta), RHO, U0, V0), [U0 - 20.0, V0])


def test_transform_and_inverse_round_trip():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-10, 10, (50, 2))
    p_t, theta = np.array([1.5, 0.25]), 1.1
    ego = to_egocentric(pts, p_t, theta)
    assert np.allclose(from_egocentric(ego, p_t, theta), pts)
    assert np.allclose(np.hypot(*ego.T), np.hypot(*(pts - p_t).T))  # a rigid motion
    uv = ego_to_pixel(ego, RHO, U0, V0)
    assert np.allclose(pixel_to_ego(uv, RHO, U0, V0), ego)
    tf = BEVTransform((1.5, 0.25), theta, RHO, (201, 201))
    assert np.allclose(tf.pixel_to_plane(tf.plane_to_pixel(pts)), pts)
    A = tf.plane_affine()
    assert np.allclose(pts @ A[:, :2].T + A[:, 2], tf.plane_to_pixel(pts))


def test_grid_affine_maps_cell_centres():
    frame = GridFrame((-2.0, 1.0), 0.1, (30, 40))
    tf = BEVTransform((0.0, 2.0), 0.7, 0.05, (101, 101))
    cells = np.array([[0, 0], [5, 9], [29, 39]])
    xy = np.stack([cells[:, 1], cells[:, 0]], axis=1)  # image coordinates of the grid: x = col, y = row
    G = tf.grid_affine(frame)
    assert np.allclose(xy @ G[:, :2].T + G[:, 2], tf.plane_to_pixel(frame.to_plane(cells)))


def test_three_registered_views():
    assert BEV_VIEWS.names() == ["agent_heading_up", "agent_north_up", "global_north_up"]
    agent, heading = np.array([4.0, 4.0]), np.pi / 2
    box = np.array([[0.0, 0.0], [20.0, 10.0]])
    hu = make_view("agent_heading_up", box, agent, heading, (100, 100), 0.05)
    nu = make_view("agent_north_up", box, agent, heading, (100, 100), 0.05)
    gn = make_view("global_north_up", box, agent, heading, (100, 100), 0.05)
    ahead = agent + [0.0, 1.0]  # heading pi/2 faces +Y2
    assert np.allclose(hu.plane_to_pixel(ahead), [hu.u0, hu.v0 - 20])  # up in heading-up
    assert np.allclose(nu.plane_to_pixel(ahead), [nu.u0 - 20, nu.v0])  # left in north-up
    uv = gn.plane_to_pixel(box)  # the whole box fits, 5 % margin, centred
    assert uv.min() >= 0 and uv.max() <= 99 and np.isclose(gn.meters_per_pixel, 20 / 99 * 1.05)
    with pytest.raises(RegistryError, match="did you mean 'agent_heading_up'"):
        make_view("agent_heading", box, agent, heading, (100, 100), 0.05)
