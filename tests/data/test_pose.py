import math

import numpy as np
import pytest

from evaltool.data.pose import (
    camera_pose_habitat,
    facing_direction,
    habitat_to_plane,
    heading_to_quaternion,
    plane_to_habitat,
    quaternion_to_heading,
    ros_to_habitat,
    wrap_angle,
)


@pytest.mark.parametrize("theta", [0.0, 0.3, math.pi / 2, -2.0, math.pi])
def test_heading_quaternion_round_trip(theta):
    assert wrap_angle(quaternion_to_heading(heading_to_quaternion(theta))) == pytest.approx(wrap_angle(theta))


def test_habitat_conventions():
    np.testing.assert_allclose(facing_direction(0.0), [0, 0, -1], atol=1e-12)  # heading 0 faces -Z
    np.testing.assert_allclose(facing_direction(math.pi / 2), [-1, 0, 0], atol=1e-12)  # turning left faces -X
    # the real episode start rotation [0, 0.5, 0, 0.866] is a 60 deg left turn
    assert quaternion_to_heading([-0.0, 0.49999999999999983, 0.0, 0.8660254037844387]) == pytest.approx(math.pi / 3)


def test_plane_frame_makes_heading_the_ccw_angle():
    for theta in (0.0, 0.7, 2.5, -1.2):
        d = habitat_to_plane(facing_direction(theta))
        np.testing.assert_allclose(d, [math.cos(theta), math.sin(theta)], atol=1e-12)
    p = np.array([[1.5, 0.2, -3.0]])
    np.testing.assert_allclose(plane_to_habitat(habitat_to_plane(p), 0.2), p)


def test_ros_world_maps_onto_the_plane():
    # ROS x forward, y left, z up: its ground plane is our plane
    q = ros_to_habitat(np.array([2.0, 1.0, 0.5]))
    np.testing.assert_allclose(q, [-1.0, 0.5, -2.0])
    np.testing.assert_allclose(habitat_to_plane(q), [2.0, 1.0])


def test_camera_pose_is_a_right_handed_opencv_camera():
    T = camera_pose_habitat([1.0, 0.0, 2.0], heading=0.4)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], facing_direction(0.4), atol=1e-12)  # optical axis = facing
    assert R[1, 1] == pytest.approx(-1.0)  # image y points down (world -Y)
