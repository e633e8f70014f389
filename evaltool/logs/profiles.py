"""Import profiles: which topics and frames of a robot log make an episode (YAML, validated here).

Shipped profiles live in ``evaltool/logs/profiles/<name>.yaml``; a path to a YAML file works too.
Precedence: dataclass defaults < profile file < command-line overrides.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError
from evaltool.io.yamlfiles import load_yaml

PROFILE_DIR = Path(__file__).with_name("profiles")
POSE_SOURCES = ("tf", "odom", "pose", "static")


@dataclass(frozen=True)
class ImportProfile:
    """How to turn a ROS log into an episode log.

    Attributes:
        name: profile name, recorded in the log.
        depth_topic: ``sensor_msgs/Image`` or ``CompressedImage`` depth topic; ``None`` for a pose-only log.
        color_topic: colour image topic, or ``None``.
        depth_info_topic: ``CameraInfo`` of the depth stream (required with ``depth_topic``).
        color_info_topic: ``CameraInfo`` of the colour stream, or ``None`` (then colour is taken as
            registered to depth).
        pose: where the base pose comes from: ``tf`` (chain ``world_frame -> base_frame``), ``odom``
            (``nav_msgs/Odometry`` on ``pose_topic``), ``pose`` (``geometry_msgs/PoseStamped``) or
            ``static`` (a stand-in: identity base pose, recorded as such in the log).
        pose_topic: the odometry / PoseStamped topic for ``pose: odom`` / ``pose: pose``.
        world_frame: the fixed frame (ROS, z up) poses are expressed in.
        base_frame: the robot base frame.
        camera_frame: the depth camera's optical frame in tf, or ``None``: then the camera is taken to
            look along the base's +x at ``camera_height_m`` (a stand-in, recorded in the log).
        camera_height_m: height of that stand-in camera above the base (m).
        time_source: ``header`` (message header stamps) or ``log`` (bag receive times) for images and poses.
        sync_tolerance_s: colour frames pair with the nearest depth frame within this (s).
        pose_tolerance_s: how far past its first/last sample a transform may be held (s).
        pose_interpolation: ``interpolate`` (linear / slerp between samples) or ``nearest``.
        max_frames: import at most this many frames or pose samples (``None``: all).
    """

    name: str = "custom"
    depth_topic: str | None = None
    color_topic: str | None = None
    depth_info_topic: str | None = None
    color_info_topic: str | None = None
    pose: str = "tf"
    pose_topic: str | None = None
    world_frame: str = "map"
    base_frame: str = "base_link"
    camera_frame: str | None = None
    camera_height_m: float = 1.0
    time_source: str = "header"
    sync_tolerance_s: float = 0.05
    pose_tolerance_s: float = 0.1
    pose_interpolation: str = "interpolate"
    max_frames: int | None = None

    def __post_init__(self):
        checks = (
            ("pose", self.pose, POSE_SOURCES),
            ("time_source", self.time_source, ("header", "log")),
            ("pose_interpolation", self.pose_interpolation, ("interpolate", "nearest")),
        )
        for key, value, allowed in checks:
            if value not in allowed:
                raise ConfigError(f"profile {self.name}: {key} must be one of {', '.join(allowed)}, got {value!r}")
        if self.pose in ("odom", "pose") and not self.pose_topic:
            raise ConfigError(f"profile {self.name}: pose: {self.pose} needs pose_topic")
        if self.depth_topic and not self.depth_info_topic:
            raise ConfigError(f"profile {self.name}: depth_topic needs depth_info_topic (the camera intrinsics)")
        for key in ("sync_tolerance_s", "pose_tolerance_s", "camera_height_m"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"profile {self.name}: {key} = {value!r}: expected a finite number >= 0")
        if self.max_frames is not None and (isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) or self.max_frames < 1):
            raise ConfigError(f"profile {self.name}: max_frames = {self.max_frames!r}: expected an integer >= 1 (omit it for all frames)")


FIELDS = {f.name for f in dataclasses.fields(ImportProfile)}


def shipped_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(spec: str | Path | None, overrides: dict[str, Any] | None = None) -> ImportProfile:
    """A shipped profile by name, a YAML file by path, or the defaults (``None``), with overrides applied.

    The file's fields are type-checked (a wrong type is one ConfigError naming the file and the key)."""
    values: dict[str, Any] = {}
    source = "defaults"
    if spec:
        path = Path(spec)
        if not path.suffix and (PROFILE_DIR / f"{spec}.yaml").is_file():
            path = PROFILE_DIR / f"{spec}.yaml"
        if not path.is_file():
            near = difflib.get_close_matches(str(spec), shipped_profiles(), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ConfigError(f"unknown profile {spec!r} (shipped: {', '.join(shipped_profiles())}{hint})")
        source = str(path)
        values = load_yaml(path, "import profile")
        if values is None:
            values = {}
        if not isinstance(values, dict):
            raise ConfigError(f"a profile is a mapping of fields, found {type(values).__name__}", path=path)
        values.setdefault("name", path.stem)
    for key in values:
        if key not in FIELDS:
            near = difflib.get_close_matches(str(key), sorted(FIELDS), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ConfigError(f"unknown profile field {key!r}{hint}", path=None if source == "defaults" else source)
    profile = build_dataclass(ImportProfile, values, path=None if source == "defaults" else source)
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    return build_dataclass(ImportProfile, given, base=profile) if given else profile
