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
