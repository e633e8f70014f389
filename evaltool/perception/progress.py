"""The instruction manager's products: a sub-goal and the progress q_t over the sub-goals.

Kept apart from :mod:`evaltool.agent` so perception components never import the agent package.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from evaltool.errors import ConfigError


@dataclass(frozen=True)
class SubGoal:
    """One step of a decomposed instruction, as an instruction manager derived it.

    Attributes:
        text: the step's words.
        landmarks: the landmark query labels (e.g. ``("couch", "kitchen counter")``); empty: none.
        verb: the motion verb (``walk``, ``turn``, ``stop``, ...), ``None`` when there is none.
        relation: the spatial relation to the landmarks (``between``, ``past``, ``toward``, ...).
        direction: ``left`` / ``right`` / ``straight`` / ``around`` where the step names one.
        places: rooms and structure the step names (``kitchen``, ``door``, ``stairs``); not queried.
    """

    text: str
    landmarks: tuple[str, ...] = ()
    verb: str | None = None
    relation: str | None = None
    direction: str | None = None
    places: tuple[str, ...] = ()


@dataclass(frozen=True)
class Progress:
    """Instruction progress q_t: ``n`` sub-goals, the active index and the completed set.

    ``active == n`` once every sub-goal is complete. Immutable: :meth:`advance` returns a new one.
    """

    n: int
    active: int = 0
    completed: frozenset[int] = frozenset()

    def __post_init__(self):
        if self.n < 0 or not 0 <= self.active <= self.n:
            raise ConfigError(f"progress: active index {self.active} outside 0..{self.n}")

    @property
    def done(self) -> bool:
        return self.active >= self.n

    def advance(self) -> Progress:
        """The active sub-goal completed; the next one becomes active (no-op when all are done)."""
        if self.done:
            return self
        return replace(self, active=self.active + 1, completed=self.completed | {self.active})

    def completed_flags(self) -> list[bool]:
        """One flag per sub-goal (the log's ``completed`` field)."""
        return [i in self.completed for i in range(self.n)]
