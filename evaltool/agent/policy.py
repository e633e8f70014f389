"""What a closed-loop policy is: it drives one :class:`~evaltool.sim.env.SimEnv` episode to its end.

A policy class carries its config dataclass as ``Config`` and registers in :data:`POLICIES`. The
runner calls :meth:`Policy.run_episode` with a reset-free env (the policy resets it) and an
:class:`EpisodeHooks` that records decisions; the actions themselves are seen by the runner through
the env, so a policy never writes logs. The runner also passes the episode's privileged
:class:`~evaltool.agent.truth.GroundTruth` handle (``truth``); a policy hands it only to components
that declare ``privileged = True``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from evaltool.configs import build_dataclass, to_plain
from evaltool.registry import Registry


class EpisodeHooks:
    """Receives a policy's decisions; this base ignores them (the recorder overrides it)."""

    def on_decision(self, index: int, *, candidates: list[dict[str, Any]], candidate_id: int | None,
                    rationale: str, target=None, stop: bool = False, decision_maker: str = "",
                    bev: Callable[[], np.ndarray] | None = None, subinstruction_complete: bool = False,
                    cache_key: str | None = None) -> None:
        """Decision ``index`` (0-based) at the current step: the candidates offered (JSON-ready dicts
        with ``id``, ``kind``, ``position``), the choice, its rationale, and a callable that renders
        the BEV the decision maker saw (called only when the hook keeps that image)."""

    def on_progress(self, index: int, active: int, completed: list[bool], query: tuple[str, ...]) -> None:
        """Instruction progress q_t before decision ``index``: active sub-goal, completed flags, query."""

    def on_perception(self, index: int, record: dict[str, Any], *, trigger: str, segmenter: str,
                      landmarks: list[dict[str, Any]] | None = None) -> None:
        """Steps 3-4 at decision ``index``: the record (``DecisionRecord.as_dict``: fired, query,
        visible, relevant, cost) and, when the memory changed, its entries."""


@dataclass(frozen=True)
class EpisodeOutcome:
    """How a policy's episode ended.

    Attributes:
        reason: ``stop`` (STOP called), ``step-limit`` (the simulator's limit ended it) or a
            policy-specific reason (e.g. ``no-candidates``).
        decisions: decisions made (the reference policy makes none).
        stats: counters for the per-episode row (e.g. follower outcomes), JSON-ready.
    """

    reason: str
    decisions: int = 0
    stats: dict[str, Any] = field(default_factory=dict)


class Policy(ABC):
    """A closed-loop policy. Subclasses set ``name``, ``Config`` and implement :meth:`run_episode`."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = object

    def __init__(self, config: Any = None):
        self.config = config if config is not None else self.Config()

    @property
    def needs_rgb(self) -> bool:
        """Whether the policy reads RGB images (the runner renders them only then or for logs)."""
        return False

    def unread_config(self) -> dict[str, str]:
        """Config fields (of ``describe()["config"]``) that no component of this policy reads, each
        with the reason: they cannot change a result, so a run's identity leaves them out and rows
        that differ only in them are one run."""
        return {}

    def unmeasured_text(self, fields) -> str:
        """What a table cell says for a row whose axis is only ``fields`` of :meth:`unread_config`:
        the row's run is another row's, so its numbers would measure nothing of its own."""
        unread = self.unread_config()
        return "not measurable: " + "; ".join(sorted({unread[f] for f in fields if f in unread}))

    def frame_stride(self, preset) -> int:
        """k > 1: between decisions the policy reads only every k-th depth pixel along both axes (no
        instance ids, no RGB), so the runner may hand it sparse frames (``SparseFrames(stride=k)``)
        and the policy asks ``env.full_observation()`` where it needs a whole frame. 1: full frames."""
        return 1

    def frame_ceiling(self, preset) -> tuple[float, float] | None:
        """``(height, min_depth)`` where, between decisions, the policy also ignores every depth point
        at or above ``height`` over the agent's floor and every depth below ``min_depth`` (an obstacle
        map's ``z_max`` and ``min_depth``): the runner's sparse frames then leave out the pixel rows
        that can only give such points (``SparseFrames(ceiling=...)``). ``None``: every row."""
        return None

    @property
    @abstractmethod
    def stand_ins(self) -> tuple[str, ...]:
        """What in this policy is not the real component (for the run manifest)."""

    def describe(self) -> dict[str, Any]:
        """The manifest's view of the policy: name, decision maker, candidate set, semantics, config."""
        return {"policy": self.name, "decision_maker": None, "candidate_set": None, "semantic_scope": None,
                "stand_ins": list(self.stand_ins), "config": to_plain(self.config)}

    @abstractmethod
    def run_episode(self, env, hooks: EpisodeHooks, truth=None) -> EpisodeOutcome:
        """Reset ``env`` and act until it is done (STOP or the step limit); ``truth`` is the
        episode's :class:`~evaltool.agent.truth.GroundTruth` (``None``: built from ``env`` where needed)."""


#: closed-loop policies by name (classes; :func:`make_policy` builds one)
POLICIES: Registry[type[Policy]] = Registry("policy", base=Policy)


def make_policy(name: str, config: Mapping[str, Any] | Any = None, *, path=None) -> Policy:
    """A policy by name; ``config`` is its ``Config`` instance or a mapping validated against it."""
    cls = POLICIES.get(name)
    if config is None or not isinstance(config, Mapping):  # a Config instance (a parent's too: the class checks it)
        return cls(config)
    return cls(build_dataclass(cls.Config, config, path=path, where="policy_config"))
