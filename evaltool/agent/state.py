"""The agent state ``M_t = (M_G, M_S, E_t, q_t)`` of one episode (the paper's loop).

``M_G`` is the :class:`~evaltool.geometry.obstacle_map.ObstacleMap`; ``M_S`` the landmark memory
(:class:`~evaltool.perception.memory.LandmarkMemory`); ``E_t`` a ring buffer of the last k
observations (:class:`FrameBuffer`); ``q_t`` the instruction progress (:class:`Progress`). The loop
owns one :class:`AgentState`; a decision sees :meth:`AgentState.view`, a read-only snapshot.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

from evaltool.data.observation import TruthFrame
from evaltool.errors import ConfigError
from evaltool.perception.progress import Progress

__all__ = ["AgentState", "AgentStateView", "FrameBuffer", "Progress"]


class FrameBuffer:
    """E_t: the last ``k`` observations (``k = 0`` keeps none). A privileged frame (``TruthFrame``)
    is kept without its instance image: that is the simulator's ground truth, never part of what a
    non-privileged component sees."""

    def __init__(self, k: int):
        if k < 0:
            raise ConfigError(f"frame_memory = {k!r}: expected a count >= 0")
        self.k = int(k)
        self._frames: deque = deque(maxlen=max(self.k, 1))

    def push(self, obs) -> None:
        if self.k == 0 or obs is None:
            return
        if isinstance(obs, TruthFrame):
            obs = obs.public()
        self._frames.append(obs)

    def frames(self) -> tuple:
        """Oldest first."""
        return tuple(self._frames) if self.k else ()

    def __len__(self) -> int:
        return len(self._frames) if self.k else 0


@dataclass(frozen=True)
class AgentStateView:
    """What a decision sees of M_t.

    Attributes:
        omap: M_G (read it; do not update it).
        landmarks: M_S entries at this decision (``LandmarkEntry`` snapshots), empty without memory.
        frames: E_t, oldest first, without instance images.
        progress: q_t.
        query: the active landmark query (labels) the loop used at this decision.
    """

    omap: Any
    landmarks: tuple = ()
    frames: tuple = ()
    progress: Progress | None = None
    query: tuple[str, ...] = ()


class AgentState:
    """M_t of one episode: the four parts, each with one writer (see the module docstring)."""

    def __init__(self, omap, memory=None, frames: FrameBuffer | None = None, progress: Progress | None = None):
        self.omap = omap
        self.memory = memory
        self.frames = frames if frames is not None else FrameBuffer(0)
        self.progress = progress if progress is not None else Progress(0)
        self.query: tuple[str, ...] = ()

    def observe(self, obs) -> None:
        """Step 1 of the loop: the observation updates M_G and enters E_t."""
        self.omap.update(obs)
        self.frames.push(obs)

    def view(self) -> AgentStateView:
        entries = tuple(self.memory.snapshot()) if self.memory is not None else ()
        return AgentStateView(self.omap, entries, self.frames.frames(), self.progress, tuple(self.query))
