"""Triggers (``TRIGGERS``): whether to ground the query now (z_t, the paper's step 3).

- ``periodic``: every ``period`` decisions (decision 0, period, 2 period, ...).
- ``visibility``: whenever some queried label is judged visible.
- ``subinstruction``: when a queried label is judged visible and not yet reliably localized in M_S,
  then not again for ``cooldown`` decisions while the query stays the same, unless that grounding was
  unreliable (no usable mask, or an entry whose observed centres disagree), which lifts the cooldown.
  A new query (the next sub-goal's landmark) starts without a cooldown.

The ``continuous`` schedule fires at every decision (:class:`AlwaysTrigger`, not registered).
:func:`make_trigger` is the one place a schedule's trigger is built.

A trigger's query is the labels it watches: under the on-demand schedule the instruction's landmark
query, whatever the scope asks the segmenter for (the dense scope prompts every category, but fires only
for something new of the instruction's query; docs/perception.md, "Dense scope and the on-demand schedule").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from evaltool.errors import ConfigError
from evaltool.registry import Registry


@dataclass(frozen=True)
class TriggerInput:
    """What a trigger reads at one decision.

    Attributes:
        index: decision index (0-based).
        query: the labels the trigger watches (the instruction's landmark query; never the dense vocabulary
            under the on-demand schedule).
        judged: label -> judged visible (the visibility judgement), for triggers that need it.
        reliable: label -> M_S holds a reliable entry of it.
    """

    index: int
    query: tuple[str, ...]
    judged: dict[str, bool]
    reliable: dict[str, bool]


class Trigger(ABC):
    """Subclasses set ``name``, ``Config``, ``needs_visibility`` and implement :meth:`decide`."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = object
    needs_visibility: ClassVar[bool] = False

    def __init__(self, config=None):
        self.config = config if config is not None else self.Config()

    def reset(self) -> None:  # noqa: B027  (optional hook)
        """A new episode."""

    @abstractmethod
    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        """(fire, reason)."""

    def feedback(self, unreliable: bool) -> None:  # noqa: B027  (optional hook)
        """After a fired grounding: whether its localization was unreliable."""


#: triggers by name (classes)
TRIGGERS: Registry[type[Trigger]] = Registry("trigger", base=Trigger)


@dataclass(frozen=True)
class NoConfig:
    """No settings."""


class AlwaysTrigger(Trigger):
    """The ``continuous`` schedule: every decision with a query."""

    name = "continuous"
    Config = NoConfig

    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        return (bool(s.query), "continuous" if s.query else "no query")


@dataclass(frozen=True)
class PeriodicConfig:
    """Attributes:
    period: decisions between two groundings (count; 1 = every decision).
    """

    period: int = 3

    def __post_init__(self):
        if self.period < 1:
            raise ConfigError(f"trigger_config.period = {self.period!r}: expected a count >= 1")


@TRIGGERS.register("periodic")
class PeriodicTrigger(Trigger):
    name = "periodic"
    Config = PeriodicConfig

    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        if not s.query:
            return False, "no query"
        fire = s.index % self.config.period == 0
        return fire, f"decision {s.index} {'is' if fire else 'is not'} a multiple of {self.config.period}"


@TRIGGERS.register("visibility")
class VisibilityTrigger(Trigger):
    name = "visibility"
    Config = NoConfig
    needs_visibility = True

    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        seen = [lab for lab in s.query if s.judged.get(lab)]
        return (bool(seen), f"judged visible: {', '.join(seen)}" if seen else "nothing queried judged visible")


@dataclass(frozen=True)
class SubinstructionConfig:
    """Attributes:
    cooldown: decisions after a grounding during which it does not fire again (count; 0 = none),
        lifted when that grounding's localization was unreliable.
    """

    cooldown: int = 3

    def __post_init__(self):
        if self.cooldown < 0:
            raise ConfigError(f"trigger_config.cooldown = {self.cooldown!r}: expected a count >= 0")


@TRIGGERS.register("subinstruction")
class SubinstructionTrigger(Trigger):
    name = "subinstruction"
    Config = SubinstructionConfig
    needs_visibility = True

    def reset(self) -> None:
        self._last: int | None = None
        self._lifted = False
        self._query: tuple[str, ...] = ()

    def __init__(self, config=None):
        super().__init__(config)
        self.reset()

    def decide(self, s: TriggerInput) -> tuple[bool, str]:
        wanted = [lab for lab in s.query if s.judged.get(lab) and not s.reliable.get(lab)]
        if not wanted:
            localized = [lab for lab in s.query if s.judged.get(lab)]
            return False, (f"visible but reliably localized: {', '.join(localized)}" if localized
                           else "active landmark not judged visible")
        cooling = self._last is not None and not self._lifted and s.query == self._query
        if cooling and s.index - self._last <= self.config.cooldown:
            return False, f"cooldown: last grounding at decision {self._last}"
        self._last, self._lifted, self._query = s.index, False, tuple(s.query)
        return True, f"judged visible, not reliably localized: {', '.join(wanted)}"

    def feedback(self, unreliable: bool) -> None:
        self._lifted = bool(unreliable)


#: the grounding schedules (SparseNav's ``schedule``): when :func:`make_trigger`'s trigger is consulted
SCHEDULES = ("continuous", "periodic", "on-demand")


def make_trigger(schedule: str, name: str, config: Any = None, *, where: str = "policy_config.trigger_config") -> Trigger:
    """The trigger of ``schedule``: :class:`AlwaysTrigger` (``continuous``), the ``periodic`` trigger
    (``periodic``) or the trigger ``name`` of :data:`TRIGGERS` (``on-demand``); ``config`` is its
    ``Config`` or a mapping validated against it (``None``: its defaults; ``continuous`` reads none)."""
    if schedule not in SCHEDULES:
        raise ConfigError(f"schedule = {schedule!r}: expected one of {', '.join(SCHEDULES)}")
    if schedule == "continuous":
        return AlwaysTrigger()
    return TRIGGERS.spec("periodic" if schedule == "periodic" else name, config, where=where).build()
