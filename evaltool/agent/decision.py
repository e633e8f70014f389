"""Decision makers: given the candidates of one decision, pick one (or stop).

The SparseNav loop (:mod:`evaltool.agent.sparsenav`) calls whichever maker its config names through
this interface and never knows which it runs. A privileged maker (a stand-in that knows the goal)
sets ``privileged = True``; the loop then fills :attr:`DecisionContext.goal_distance` from the
simulator, and leaves it ``None`` for every other maker.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from evaltool.registry import Registry


@dataclass(frozen=True)
class DecisionContext:
    """What a decision maker sees at one decision.

    Attributes:
        episode: the episode (instruction, sub-instructions; goals only for privileged makers' use).
        index: decision number in the episode (0-based).
        step: actions taken so far.
        agent_plane: (2,) agent plane position (m).
        heading: agent heading (rad, plane = Habitat).
        candidates: the candidates (:class:`evaltool.geometry.candidates.Candidate`), ids on the BEV.
        omap: the obstacle map M_G.
        bev: renders the BEV image the maker would see ((H, W, 3) uint8), on demand.
        goal_distance: privileged makers only: (N, 3) Habitat points -> (N,) geodesic distance to
            the goal (m) from the simulator's distance field; ``None`` for everyone else.
    """

    episode: Any
    index: int
    step: int
    agent_plane: np.ndarray
    heading: float
    candidates: list
    omap: Any
    bev: Callable[[], np.ndarray] | None = None
    goal_distance: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass(frozen=True)
class Decision:
    """A maker's answer: a candidate id (``None``: none chosen), stop, rationale, progress flag."""

    candidate_id: int | None
    stop: bool = False
    rationale: str = ""
    subinstruction_complete: bool = False


class DecisionMaker(ABC):
    """Chooses among candidates. Subclasses set ``name``, ``Config``, ``stand_ins`` and ``privileged``."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = object
    privileged: ClassVar[bool] = False
    stand_ins: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: Any = None):
        self.config = config if config is not None else self.Config()

    def reset(self, episode) -> None:  # noqa: B027  (optional hook)
        """Called at the start of each episode."""

    @abstractmethod
    def decide(self, ctx: DecisionContext) -> Decision:
        """The decision for ``ctx``."""

    def check_stop(self, ctx: DecisionContext) -> str | None:
        """Execution feedback after each action toward a candidate: a reason to stop now, or ``None``
        to keep executing (the default; a VLM maker is only consulted at decisions)."""
        return None


#: decision makers by name (classes)
DECISION_MAKERS: Registry[type[DecisionMaker]] = Registry("decision maker")
