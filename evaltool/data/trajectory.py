"""Trajectories: the ordered steps an agent took in one episode.

The first record is the start pose; each later record is the pose after one action, so turns repeat
positions. ``stop_called`` is true only when the agent ended the episode with STOP.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """The poses of one episode, as arrays (the form the metrics read).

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

    def unique_positions(self) -> np.ndarray:
        """Positions with consecutive exact duplicates removed (VLN-CE's nDTW input)."""
        p = self.positions
        if len(p) < 2:
            return p
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.any(p[1:] != p[:-1], axis=1)
        return p[keep]
