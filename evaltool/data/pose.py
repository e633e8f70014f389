"""Habitat pose conventions: y up, heading 0 faces -Z, positive heading turns left.

A heading ``theta`` is a rotation about +Y. Quaternions are ``(x, y, z, w)`` as in Habitat episode
files. The facing direction of heading ``theta`` is ``(-sin theta, 0, -cos theta)``.
"""

from __future__ import annotations

import math

import numpy as np


def heading_to_quaternion(theta: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``theta`` radians about +Y."""
    return (0.0, math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0))


def quaternion_to_heading(q) -> float:
    """Heading (radians, in (-pi, pi]) of the yaw part of a quaternion ``(x, y, z, w)``.

    The facing direction is the quaternion applied to -Z, projected on the floor plane.
    """
    x, y, z, w = (float(v) for v in q)
    # third column of the rotation matrix, negated: R @ (0, 0, -1)
    fx = -(2.0 * (x * z + w * y))
    fz = -(1.0 - 2.0 * (x * x + y * y))
    return math.atan2(-fx, -fz)


def facing_direction(theta: float) -> np.ndarray:
    """Unit vector (x, y, z) the agent faces at heading ``theta``."""
    return np.array([-math.sin(theta), 0.0, -math.cos(theta)])


def wrap_angle(theta):
    """Wrap an angle (or array of angles) to (-pi, pi]."""
    wrapped = np.remainder(np.asarray(theta, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    wrapped = np.where(wrapped == -np.pi, np.pi, wrapped)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


# --- frames ---------------------------------------------------------------------------------------
# Habitat world: x right, y up, z backwards (heading 0 faces -Z).
# Plane (the 2-D frame of BEV maps): X2 = -z, Y2 = -x. Heading theta then faces
# (cos theta, sin theta) in the plane, counter-clockwise = turning left, exactly the frame in which
# the paper writes l_i = p_t + d_l [cos(theta + phi_i), sin(theta + phi_i)]. It equals the ground
# plane of a ROS (REP-103, z up, x forward, y left) world frame.
# Camera: OpenCV optical frame (x right, y down, z forward), as open3d ray casting and ROS
# ``*_optical_frame`` use; ``T_world_camera`` maps camera coordinates to world coordinates.


def habitat_to_plane(points) -> np.ndarray:
    """(..., 3) Habitat points -> (..., 2) plane coordinates ``(-z, -x)``."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:  # one point (the common case per action): without np.stack's overhead
        return np.array([-p[2], -p[0]])
    return np.stack([-p[..., 2], -p[..., 0]], axis=-1)


def plane_to_habitat(points_2d, height: float | np.ndarray = 0.0) -> np.ndarray:
    """(..., 2) plane coordinates (and a height, y) -> (..., 3) Habitat points."""
    q = np.asarray(points_2d, dtype=float)
    y = np.broadcast_to(np.asarray(height, dtype=float), q.shape[:-1])
    return np.stack([-q[..., 1], y, -q[..., 0]], axis=-1)


def ros_to_habitat(points) -> np.ndarray:
    """(..., 3) points of a ROS z-up world frame -> Habitat ``(-y, z, -x)``."""
    p = np.asarray(points, dtype=float)
    return np.stack([-p[..., 1], p[..., 2], -p[..., 0]], axis=-1)


#: rotation taking ROS-world vectors to Habitat-world vectors (``ros_to_habitat`` as a matrix)
R_HABITAT_FROM_ROS = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products and differences (np.cross costs 50 us a call)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def camera_pose_habitat(position, heading: float, pitch: float = 0.0) -> np.ndarray:
    """4x4 ``T_world_camera`` of an OpenCV-convention camera at ``position`` (Habitat frame).

    The camera looks along the agent's facing direction (tilted up by ``pitch`` radians), image
    x to the agent's right, image y down.
    """
    forward = facing_direction(heading)
    up = np.array([0.0, 1.0, 0.0])
    if pitch:
        forward = np.cos(pitch) * forward + np.sin(pitch) * up
    right = _cross3(forward, up)
    right /= np.linalg.norm(right)
    down = _cross3(forward, right)
    T = np.eye(4)
    T[:3, 0] = right
    T[:3, 1] = down
    T[:3, 2] = forward
    T[:3, 3] = np.asarray(position, dtype=float)
    return T
