"""Episode records: what an agent is asked to do, and the ground truth that scores it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Goal:
    """A navigation goal: a position (m, Habitat frame) and the success radius (m)."""

    position: np.ndarray
    radius: float | None = 3.0


@dataclass(frozen=True)
class SubInstruction:
    """One step of a decomposed instruction.

    ``landmarks`` are the category labels the step names (e.g. ``("couch",)``), the text prompt for
    open-vocabulary grounding; ``landmark_ids`` the scene object instances they refer to, where an
    annotation knows them (used for trigger relevance and localization error).
    """

    text: str
    landmarks: tuple[str, ...] = ()
    landmark_ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class Instruction:
    """The natural-language instruction. RxR fields are ``None`` for R2R."""

    text: str
    tokens: tuple[int, ...] = ()
    instruction_id: str | None = None
    language: str | None = None
    annotator_id: str | None = None
    edit_distance: float | None = None
    timed_instruction: tuple[dict[str, Any], ...] | None = None


@dataclass(frozen=True)
class LandmarkAnnotation:
    """A scene object an instruction refers to: id, category, centre (m) and optional box extents (m)."""

    object_id: str
    category: str
    center: np.ndarray
    extents: np.ndarray | None = None


@dataclass(frozen=True)
class Episode:
    """One VLN-CE episode.

    Attributes:
        episode_id: the episode id as a string (files store ints; gt files use str keys).
        scene_id: e.g. ``mp3d/<scan>/<scan>.glb``.
        start_position: (3,) metres.
        start_rotation: quaternion ``(x, y, z, w)``.
        goals: one or more goals; distance to goal is the minimum over them.
        instruction: the instruction.
        sub_instructions: optional decomposition with landmark queries.
        reference_path: (K, 3) waypoints of the reference route (metres).
        gt_locations: (L, 3) dense ground-truth locations from the gt file, used by nDTW/SDTW/CLS.
        split: e.g. ``val_unseen``.
        landmarks: optional landmark annotations.
        trajectory_id: the source path id, where known.
        info: other fields of the file (e.g. ``geodesic_distance``), kept verbatim.
    """

    episode_id: str
    scene_id: str
    start_position: np.ndarray
    start_rotation: tuple[float, float, float, float]
    goals: tuple[Goal, ...]
    instruction: Instruction
    reference_path: np.ndarray
    sub_instructions: tuple[SubInstruction, ...] = ()
    gt_locations: np.ndarray | None = None
    split: str | None = None
    landmarks: tuple[LandmarkAnnotation, ...] = ()
    trajectory_id: str | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def scan(self) -> str:
        """The scene name: ``mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb`` -> ``zsNo4HB9uLZ``."""
        base = self.scene_id.replace("\\", "/").rsplit("/", 1)[-1]
        return base.split(".", 1)[0]

    @property
    def goal_positions(self) -> np.ndarray:
        """(G, 3) array of goal positions."""
        return np.stack([np.asarray(g.position, dtype=float) for g in self.goals])
