"""One RGB-D observation with its camera model and pose: what the simulator renders and what an
open-loop replay of a log yields. The geometry and perception code read only this.

An :class:`Observation` has no instance image: which object each pixel shows is the simulator's
ground truth. The privileged :class:`TruthFrame` (an observation with its instance image) is handed
out only by the :class:`~evaltool.agent.truth.GroundTruth` handle, and by the simulator and log
reader to the infrastructure that builds that handle and records the truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; ``width`` x ``height`` is the image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_hfov(cls, hfov_deg: float, width: int, height: int) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre (Habitat's pinhole model)."""
        f = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
        return cls(fx=float(f), fy=float(f), cx=width / 2.0, cy=height / 2.0, width=int(width), height=int(height))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Observation:
    """An RGB-D frame.

    Attributes:
        depth: (H, W) float32 planar z-depth in metres; 0, NaN or inf mark invalid pixels.
        intrinsics: the depth camera's intrinsics (RGB is registered to depth when both are given).
        T_world_camera: 4x4 pose of the OpenCV-convention camera in the Habitat world frame.
        timestamp_ns: time of the frame.
        rgb: (H, W, 3) uint8, or ``None``.
        agent_position: (3,) agent base position (Habitat frame), floor level.
        agent_heading: radians, Habitat convention.
        extras: anything else a source provides (e.g. ``"source": "replay:file.mcap"``).
    """

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    T_world_camera: np.ndarray
    timestamp_ns: int = 0
    rgb: np.ndarray | None = None
    agent_position: np.ndarray | None = None
    agent_heading: float | None = None
    extras: dict = field(default_factory=dict)


#: the fields every observation has (a :class:`TruthFrame`'s public part)
_PUBLIC = tuple(f.name for f in fields(Observation))


@dataclass(frozen=True)
class TruthFrame(Observation):
    """Privileged: an observation with the simulator's instance image. Only the ground-truth handle
    hands one to a component (a privileged one); :meth:`public` is what every other component sees.

    Attributes (besides :class:`Observation`'s):
        instance_ids: (H, W) int32 object instance per pixel at depth resolution (-1 none), or
            ``None`` where the source has none (a sparse frame, a log without ``/truth/instances``).
    """

    instance_ids: np.ndarray | None = None

    @classmethod
    def of(cls, obs: Observation, instance_ids) -> TruthFrame:
        """``obs`` with its instance image (the arrays are shared, not copied)."""
        return cls(**{name: getattr(obs, name) for name in _PUBLIC}, instance_ids=instance_ids)

    def public(self) -> Observation:
        """The same frame without its instance image (the arrays are shared, not copied)."""
        return Observation(**{name: getattr(self, name) for name in _PUBLIC})
