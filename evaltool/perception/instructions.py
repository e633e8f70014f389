"""Instruction managers (``INSTRUCTION_MANAGERS``): instruction text -> ordered sub-goals with landmark
queries, and the progress q_t over them (the paper's loop, step 2).

- ``rules``: a rule-based parser of free-form R2R / RxR English. It splits sentences, then clauses at
  ``then`` / ``after that`` and at ``and`` / ``,`` before a motion verb; in each clause it takes the
  motion verb outside a noun phrase (``advance until the tv stand``), the turn direction, the spatial
  relation before the first landmark (``amid`` reads ``between``) and the noun phrases after a
  determiner, a one-word relation or a transitive verb (``facing sink``) as landmark labels (leading
  colour / size / ordinal / number modifiers dropped, plurals singularised, ``the top of the stairs`` and
  ``a circle of chairs`` -> the thing after ``of``, ``the table and chairs`` -> both; a relative clause
  ``that lead outside``, a post-head adjective or participle ``the door nearest`` / ``leading out`` and
  a direction's adjective ``an immediate right`` are no label; ``fire place`` -> ``fireplace``).
  Rooms (``kitchen``, ``living room``) and structure (``door``, ``stairs``, ``hallway``) go to
  :attr:`SubGoal.places`, not to the query: an open-vocabulary segmenter is asked for objects. It
  never reads the benchmark's gold sub-instructions. The parser is
  :mod:`evaltool.perception.instruction_parser`.
- ``annotated``: the benchmark's gold decomposition (generated episodes), read through the
  privileged :class:`~evaltool.agent.truth.GroundTruth` handle: a stand-in and the upper bound.

Every manager shares the progress logic: :meth:`InstructionManager.start`, :meth:`query` (the active
sub-goal's labels; with ``lookahead`` the next landmark-bearing sub-goal's labels join without
advancing), :meth:`active_labels` (the active sub-goal's labels alone, what trigger relevance is judged
against) and :meth:`items` (completed / current / upcoming). ``rules`` looks one landmark-bearing
sub-goal ahead by default; ``instruction_manager_config: {lookahead: false}`` gives the paper's query
Q_i = Landmark(s_i), the active sub-goal's labels only (:class:`RulesManagerConfig`,
:meth:`RulesInstructionManager.query`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.instruction_parser import parse_clause, sentence_clauses
from evaltool.perception.progress import Progress, SubGoal
from evaltool.registry import Registry


class InstructionManager(ABC):
    """Decomposes an instruction and tracks progress. Subclasses implement :meth:`decompose` and set
    ``name``, ``privileged`` (reads the :class:`~evaltool.agent.truth.GroundTruth` handle) and ``stand_ins``.

    ``joins_at_transition``: the loop adds the next landmark-bearing sub-goal's labels to the query once
    every active label is reliably localized (``SparseNav``'s ``EpisodeLoop.query``); a manager asked
    for the paper's query alone turns it off.
    """

    name: ClassVar[str] = ""
    privileged: ClassVar[bool] = False
    stand_ins: ClassVar[tuple[str, ...]] = ()
    joins_at_transition: bool = True

    @abstractmethod
    def decompose(self, text: str, truth=None) -> tuple[SubGoal, ...]:
        """Ordered sub-goals of ``text``; an empty or whitespace instruction is a ``PerceptionError``."""

    @staticmethod
    def full(text: str, sub_goals: tuple[SubGoal, ...]) -> tuple[SubGoal, ...]:
        """``full`` instruction mode: one sub-goal with the whole text and every sub-goal's labels."""
        labels = tuple(dict.fromkeys(lab for g in sub_goals for lab in g.landmarks))
        places = tuple(dict.fromkeys(p for g in sub_goals for p in g.places))
        return (SubGoal(text=text.strip(), landmarks=labels, verb=sub_goals[0].verb if sub_goals else None,
                        places=places),)

    @staticmethod
    def start(sub_goals: tuple[SubGoal, ...]) -> Progress:
        return Progress(len(sub_goals))

    @staticmethod
    def query(sub_goals: tuple[SubGoal, ...], progress: Progress, lookahead: bool = False) -> tuple[str, ...]:
        """The active sub-goal's labels; with ``lookahead`` also the next landmark-bearing sub-goal's
        (progress does not move). Empty when every sub-goal is done or none names a landmark."""
        if progress.done:
            return ()
        labels = list(sub_goals[progress.active].landmarks)
        if lookahead or not labels:
            nxt = next((g for g in sub_goals[progress.active + 1:] if g.landmarks), None)
            if nxt is not None:
                labels += [lab for lab in nxt.landmarks if lab not in labels]
        return tuple(labels)

    @staticmethod
    def active_labels(sub_goals: tuple[SubGoal, ...], progress: Progress) -> tuple[str, ...]:
        """The active sub-instruction's landmark query Q_i, never a look-ahead: its labels (a sub-goal
        naming none has the next landmark-bearing sub-goal's, as its query does). What trigger
        relevance is judged against, whatever a manager adds to its own query."""
        return InstructionManager.query(sub_goals, progress, lookahead=False)

    @staticmethod
    def items(sub_goals: tuple[SubGoal, ...], progress: Progress) -> dict[str, tuple[SubGoal, ...]]:
        """``completed`` / ``current`` / ``upcoming`` sub-goals (for the decision maker's prompt)."""
        a = progress.active
        return {"completed": sub_goals[:a], "current": sub_goals[a:a + 1], "upcoming": sub_goals[a + 1:]}


#: instruction managers by name (classes)
INSTRUCTION_MANAGERS: Registry[type[InstructionManager]] = Registry("instruction manager", base=InstructionManager)


def _check_text(text) -> str:
    if not isinstance(text, str) or not text.strip():
        raise PerceptionError(f"instruction text is empty or not text: {text!r}")
    return text


@dataclass(frozen=True)
class RulesManagerConfig:
    """Attributes:
    lookahead: the query holds the next landmark-bearing sub-goal's labels with the active one's
        (bool; ours, the default). ``false``: the paper's Q_i = Landmark(s_i), the active sub-goal's
        labels only, also at a transition and where the active sub-goal names none (then no query).
    """

    lookahead: bool = True

    def __post_init__(self):
        if not isinstance(self.lookahead, bool):
            raise ConfigError(f"lookahead = {self.lookahead!r}: expected true or false")


@INSTRUCTION_MANAGERS.register("rules")
class RulesInstructionManager(InstructionManager):
    """Rule-based decomposition of free-form English (module docstring); reads no gold fields.

    A clause that names no object landmark (``enter the kitchen``, ``turn left``) joins the next clause
    of its sentence, so most sub-goals carry a query (``enter the kitchen and look for the sink``).
    """

    name = "rules"
    Config = RulesManagerConfig

    def __init__(self, config: RulesManagerConfig | None = None):
        self.config = config if config is not None else RulesManagerConfig()
        self.joins_at_transition = self.config.lookahead

    def decompose(self, text: str, truth=None) -> tuple[SubGoal, ...]:
        clauses = sentence_clauses(_check_text(text))
        if not clauses:
            raise PerceptionError(f"instruction has no words: {text!r}")
        merged: list[tuple[int, str]] = []
        pending: tuple[int, str] | None = None
        for sent, clause in clauses:
            if pending is not None and pending[0] == sent:
                clause = f"{pending[1]} and {clause}"
            elif pending is not None:
                merged.append(pending)
            pending = None
            if not parse_clause(clause).landmarks:
                pending = (sent, clause)
            else:
                merged.append((sent, clause))
        if pending is not None:
            merged.append(pending)
        return tuple(parse_clause(c) for _, c in merged)

    def query(self, sub_goals: tuple[SubGoal, ...], progress: Progress, lookahead: bool = False) -> tuple[str, ...]:
        """With the ``lookahead`` setting (default): the active sub-goal's labels and always the next
        landmark-bearing sub-goal's. Without it: the active sub-goal's labels only (the paper's Q_i),
        whatever ``lookahead`` the caller passes.

        A parsed decomposition splits at every motion clause, finer than a follower's steps, and some
        of its landmarks are never seen (behind the agent, flat, off the route). Searching the next
        landmark with the active one lets a maker notice that the active step was passed unseen (the
        next landmark is localized) instead of exploring for it until the step limit. Progress does not move.
        """
        if not self.config.lookahead:
            return () if progress.done else tuple(sub_goals[progress.active].landmarks)
        return InstructionManager.query(sub_goals, progress, lookahead=True)


@INSTRUCTION_MANAGERS.register("annotated")
class AnnotatedInstructionManager(InstructionManager):
    """The benchmark's gold sub-instructions, through the ground-truth handle (a stand-in)."""

    name = "annotated"
    privileged = True
    stand_ins = ("instruction manager: annotated (the generator's gold sub-instructions and landmark labels, "
                 "read through the ground-truth handle) instead of parsing the text",)

    def decompose(self, text: str, truth=None) -> tuple[SubGoal, ...]:
        _check_text(text)
        if truth is None or not truth.sub_instructions:
            raise PerceptionError("instruction manager 'annotated' needs the benchmark's gold sub-instructions; "
                                  "this episode has none (use instruction_manager: rules)")
        out = []
        for s in truth.sub_instructions:
            parsed = parse_clause(s.text)  # verb and relation from the words; labels are gold
            out.append(SubGoal(text=s.text, landmarks=tuple(dict.fromkeys(s.landmarks)), verb=parsed.verb,
                               relation=parsed.relation, direction=parsed.direction, places=parsed.places))
        return tuple(out)
