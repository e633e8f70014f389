"""Camera and agent presets of the standard VLN-CE task settings (R2R-CE, RxR-CE / RealSense D455).

A :class:`SimPreset` is a read-only config picked by name from :data:`PRESETS`. The values are the
VLN-CE task configs' (VLN-CE's standard settings); the camera height follows the agent
height, as the issue asks ("camera at the agent's height").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from evaltool.data.observation import CameraIntrinsics
from evaltool.registry import Registry


@dataclass(frozen=True)
class SimPreset:
    """Sensors, action sizes and the agent body of one task setting.

    Attributes:
        name: the registry name.
        rgb_width: RGB image width (px).
        rgb_height: RGB image height (px).
        rgb_hfov_deg: RGB horizontal field of view (degrees).
        depth_width: depth image width (px).
        depth_height: depth image height (px).
        depth_hfov_deg: depth horizontal field of view (degrees).
        min_depth: nearest valid depth (m); nearer pixels read 0.
        max_depth: farthest valid depth (m); farther pixels (and misses) read 0.
        camera_height: camera height above the agent's base (m).
        forward_step: distance of one FORWARD action (m).
        turn_angle_deg: angle of one LEFT / RIGHT action (degrees).
        tilt_angle_deg: angle of one LOOK_UP / LOOK_DOWN action (degrees); 0 = the actions are not
            part of the action space.
        allow_sliding: on a collision, slide along the obstacle (True) or stay put (False).
        agent_radius: footprint radius (m) used for the navigable map.
        agent_height: agent height (m): obstacles between floor + 0.1 m and this height block it.
        max_steps: actions before the episode ends without STOP.
    """

    name: str
    rgb_width: int
    rgb_height: int
    rgb_hfov_deg: float
    depth_width: int
    depth_height: int
    depth_hfov_deg: float
    min_depth: float
    max_depth: float
    camera_height: float
    forward_step: float
    turn_angle_deg: float
    tilt_angle_deg: float
    allow_sliding: bool
    agent_radius: float
    agent_height: float
    max_steps: int = 500

    @cached_property  # (frozen fields: made once per preset; read at every frame)
    def rgb_intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_hfov(self.rgb_hfov_deg, self.rgb_width, self.rgb_height)

    @cached_property
    def depth_intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_hfov(self.depth_hfov_deg, self.depth_width, self.depth_height)

    @property
    def turn_angle(self) -> float:
        """One turn (radians)."""
        return math.radians(self.turn_angle_deg)

    @property
    def tilt_angle(self) -> float:
        """One tilt (radians)."""
        return math.radians(self.tilt_angle_deg)


PRESETS: Registry[SimPreset] = Registry("simulator preset", base=SimPreset)

PRESETS.add(
    "r2r",
    SimPreset(
        name="r2r",
        rgb_width=224,
        rgb_height=224,
        rgb_hfov_deg=90.0,
        depth_width=256,
        depth_height=256,
        depth_hfov_deg=90.0,
        min_depth=0.0,
        max_depth=10.0,
        camera_height=1.5,
        forward_step=0.25,
        turn_angle_deg=15.0,
        tilt_angle_deg=0.0,
        allow_sliding=True,
        agent_radius=0.1,
        agent_height=1.5,
    ),
)

PRESETS.add(
    "rxr",
    SimPreset(
        name="rxr",
        rgb_width=640,
        rgb_height=480,
        rgb_hfov_deg=79.0,
        depth_width=640,
        depth_height=480,
        depth_hfov_deg=79.0,
        min_depth=0.5,
        max_depth=5.0,
        camera_height=0.88,
        forward_step=0.25,
        turn_angle_deg=30.0,
        tilt_angle_deg=30.0,
        allow_sliding=False,
        agent_radius=0.18,
        agent_height=0.88,
    ),
)


def get_preset(preset: str | SimPreset) -> SimPreset:
    """A preset by name (or the preset itself)."""
    return preset if isinstance(preset, SimPreset) else PRESETS.get(preset)
