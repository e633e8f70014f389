"""Trajectories: the ordered steps an agent took in one episode.

The first record is the start pose; each later record is the pose after one action, so turns repeat
positions. ``stop_called`` is true only when the agent ended the episode with STOP.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Step:
    """One step record: position (m), heading (rad), stop flag, optional logged distance to goal (m)."""

    position: tuple[float, float, float]
    heading: float | None = None
    stop: bool = False
    distance_to_goal: float | None = None


@dataclass(frozen=True)
class Trajectory:
    """Array form of a sequence of steps (the form the metrics read).

    Attributes:
        episode_id: the episode this run belongs to.
        positions: (T+1, 3) positions in metres, start included.
        headings: (T+1,) radians, or ``None`` where the format has none.
        stop_called: whether STOP ended the episode.
        num_actions: actions taken (``T`` for per-action records; formats that de-duplicate
            positions only know the number of moves).
        distance_to_goal: (T+1,) simulator-logged distances (m); when present they take precedence
            over any distance provider.
        extras: other per-step arrays (length T+1), e.g. ``collisions``.
    """

    episode_id: str
    positions: np.ndarray
    stop_called: bool
    headings: np.ndarray | None = None
    num_actions: int | None = None
    distance_to_goal: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return len(self.positions) - 1 if self.num_actions is None else int(self.num_actions)

    @classmethod
    def from_steps(cls, episode_id: str, steps: list[Step]) -> Trajectory:
        positions = np.array([s.position for s in steps], dtype=float).reshape(-1, 3)
        headings = None
        if steps and all(s.heading is not None for s in steps):
            headings = np.array([s.heading for s in steps], dtype=float)
        dist = None
        if steps and all(s.distance_to_goal is not None for s in steps):
            dist = np.array([s.distance_to_goal for s in steps], dtype=float)
        return cls(
            episode_id=str(episode_id),
            positions=positions,
            stop_called=bool(steps[-1].stop) if steps else False,
            headings=headings,
            num_actions=max(len(steps) - 1, 0),
            distance_to_goal=dist,
        )

    def to_steps(self) -> list[Step]:
        n = len(self.positions)
        out = []
        for i in range(n):
            out.append(
                Step(
                    position=tuple(float(v) for v in self.positions[i]),
                    heading=None if self.headings is None else float(self.headings[i]),
                    stop=bool(self.stop_called and i == n - 1),
                    distance_to_goal=None if self.distance_to_goal is None else float(self.distance_to_goal[i]),
                )
            )
        return out

    def unique_positions(self) -> np.ndarray:
        """Positions with consecutive exact duplicates removed (VLN-CE's nDTW input)."""
        p = self.positions
        if len(p) < 2:
            return p
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.any(p[1:] != p[:-1], axis=1)
        return p[keep]
