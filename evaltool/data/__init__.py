"""Typed records of the toolkit. Depends only on numpy and the standard library.

Coordinates follow Habitat: y is up, heading 0 faces -Z, and heading grows turning left
(see :mod:`evaltool.data.pose`).
"""

from evaltool.data.episode import Episode, Goal, Instruction, LandmarkAnnotation, SubInstruction
from evaltool.data.results import EpisodeResult, ScoreResult
from evaltool.data.trajectory import Trajectory

__all__ = [
    "Episode",
    "EpisodeResult",
    "Goal",
    "Instruction",
    "LandmarkAnnotation",
    "ScoreResult",
    "SubInstruction",
    "Trajectory",
]
