"""Decision makers: given the candidates of one decision, pick one (or stop).

The SparseNav loop (:mod:`evaltool.agent.sparsenav`) calls whichever maker its config names through
this interface and never knows which it runs. Every maker sees the goal-free
:class:`~evaltool.agent.task.TaskView` and a read-only view of the agent state; a privileged maker (a
stand-in that knows the goal) sets ``privileged = True`` and the loop then fills
:attr:`DecisionContext.truth` with the :class:`~evaltool.agent.truth.GroundTruth` handle, which stays
``None`` for every other maker.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from evaltool.registry import Registry, coerce_config


@dataclass(frozen=True)
class DecisionContext:
    """What a decision maker sees at one decision.

    Attributes:
        task: the goal-free task view (instruction text, the instruction manager's sub-goals).
        index: decision number in the episode (0-based).
        step: actions taken so far.
        agent_plane: (2,) agent plane position (m).
        heading: agent heading (rad, plane = Habitat).
        candidates: the candidates (:class:`evaltool.geometry.candidates.Candidate`), ids on the BEV.
        omap: the obstacle map M_G.
        bev: renders the BEV image the maker would see ((H, W, 3) uint8), on demand.
        state: the agent state M_t at this decision (landmarks, recent frames, progress, query).
        truth: privileged makers only: the ground-truth handle (``truth.goal_distance(points)`` is
            the simulator's geodesic distance to the goal, m); ``None`` for everyone else.
        sightings: for a maker whose :meth:`DecisionMaker.recognition` is set, the frame-recognition
            stand-in's :class:`~evaltool.perception.frame_recognition.Sighting` of the instruction's
            landmark labels in the frames of E_t now (label, bearing, apparent size, frame age; plain
            data: no position, nothing that reaches the truth); empty for every other maker.
    """

    task: Any
    index: int
    step: int
    agent_plane: np.ndarray
    heading: float
    candidates: list
    omap: Any
    bev: Callable[[], np.ndarray] | None = None
    state: Any = None
    truth: Any = None
    sightings: tuple = ()


@dataclass(frozen=True)
class Decision:
    """A maker's answer: a candidate id (``None``: none chosen), stop, rationale, progress flag, and
    the record/replay cache key of the VLM reply it came from (``None`` for makers without one)."""

    candidate_id: int | None
    stop: bool = False
    rationale: str = ""
    subinstruction_complete: bool = False
    cache_key: str | None = None


class DecisionMaker(ABC):
    """Chooses among candidates. Subclasses set ``name``, ``Config``, ``stand_ins`` and ``privileged``."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = object
    privileged: ClassVar[bool] = False
    stand_ins: ClassVar[tuple[str, ...]] = ()
    #: the maker reads the RGB frames of E_t: the simulator must render RGB (else only depth renders)
    needs_rgb: ClassVar[bool] = False
    #: the maker looks at ``DecisionContext.bev`` (the BEV image); when not, the BEV settings
    #: (``bev_view``, ``bev_size``) cannot change its decisions (``Policy.unread_config``)
    reads_bev: ClassVar[bool] = False

    def __init__(self, config: Any = None):
        self.config = config if config is not None else self.Config()

    @classmethod
    def recognition(cls, config: Any) -> Any | None:
        """The :class:`~evaltool.perception.frame_recognition.FrameRecognitionConfig` this maker reads
        ``DecisionContext.sightings`` with, for its ``config``; ``None``: it reads none (the default).
        A maker that falls back on another (``config.fallback`` names it, ``config.fallback_config``
        holds its settings, as the ``vlm`` maker's) reads what its fallback reads."""
        fallback = getattr(config, "fallback", None)
        if not isinstance(fallback, str):
            return None
        fb = DECISION_MAKERS.get(fallback)
        return fb.recognition(coerce_config(fb.Config, getattr(config, "fallback_config", None), where="fallback_config"))

    def reset(self, task) -> None:  # noqa: B027  (optional hook)
        """Called at the start of each episode with its goal-free :class:`~evaltool.agent.task.TaskView`."""

    @abstractmethod
    def decide(self, ctx: DecisionContext) -> Decision:
        """The decision for ``ctx``."""

    def episode_stats(self) -> dict[str, Any]:
        """Counters of the episode for its per-episode row (e.g. VLM requests, tokens, cost); JSON-ready."""
        return {}

    def check_stop(self, ctx: DecisionContext) -> str | None:
        """Execution feedback after each action toward a candidate: a reason to stop now, or ``None``
        to keep executing (the default; a VLM maker is only consulted at decisions)."""
        return None


#: decision makers by name (classes)
DECISION_MAKERS: Registry[type[DecisionMaker]] = Registry("decision maker", base=DecisionMaker)
