"""``language-rules``: a deterministic, offline, non-privileged decision maker that follows the
instruction by rules over the structured state a VLM would see (a stand-in for the VLM).

It never looks at pixels. Per decision it reads the active sub-goal of the instruction manager (its
verb, relation, direction and landmark labels; the instruction only ever reaches it through the
manager's :class:`~evaltool.agent.task.TaskView`), the progress q_t, the landmark memory M_S (label and
centre of each entry), the sightings of the frame-recognition stand-in (which of the instruction's
labels the frames of E_t show, at what bearing and apparent size;
:mod:`evaltool.perception.frame_recognition`), the
candidates (kind, position, visited) and the agent pose, and decides:

- the active landmark is neither in M_S nor seen in E_t: explore, the nearest unvisited frontier
  (ahead preferred; a local front candidate when there is no frontier);
- ``turn`` with a direction (``turn left at the couch``): go to the landmark; within ``reach_radius``
  take the candidate farthest to the named side and complete the sub-goal;
- ``past``: go to the landmark; once within ``pass_radius``, complete (the next sub-goal leads on);
- ``between`` two landmarks: go to their midpoint (or the one known); complete there;
- ``stop`` / the last sub-goal: go to the landmark; stop within ``stop_radius``, or when no candidate
  brings the agent ``min_gain`` closer;
- every other relation (to, toward, into, at, through, ...): go to the landmark; complete within
  ``reach_radius`` or when no candidate gets closer.
M_S comes first: it has positions. A landmark M_S does not hold but E_t shows is followed by sight
(the latest frame that shows it, its largest sighting there): turn toward it (the candidate nearest
its bearing, within ``approach_deg``), and once it is *near* (in the latest frame, at least
``near_size`` of the image and within ``centred_deg`` of straight ahead) it counts as reached: stop
for the last sub-goal (also on the way, between decisions), the side candidate for a ``turn``,
complete for the others. A sub-goal whose landmark is unknown while the next one's is in M_S or seen
completes (passed unseen); with ``patience`` > 0 so does one that found nothing in that many
decisions (never the last). Without the progress q_t (progress tracking off) it cannot know which
sub-goal is active and heads for the final sub-goal's landmark. When every sub-goal is complete it
stops.

In ``full`` instruction mode the one sub-goal is the whole instruction and its labels are every
landmark in the order the instruction names them, so the route's order: the rules head for the
latest-named landmark already in M_S or seen in E_t (the farthest known point along the route; M_S's
where it is as late), explore on once they reach one that is not the last, and stop only at the
last-named landmark (within ``stop_radius``, near by sight, or when no candidate gets closer to it).

What can change its choices: the instruction manager and instruction mode (which sub-goals and
labels), progress tracking, the semantic scope, schedule, trigger, segmenter and landmark memory (what
M_S holds and when), the frame memory E_t (which frames the recognition stand-in reads: 0 = none), the
candidate set, the step budget. What cannot: the BEV view and size (it reads no BEV image), since no
rule depends on them.

The moves among candidates and by sight are in :mod:`evaltool.agent.sight_rules`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionContext, DecisionMaker
from evaltool.agent.sight_rules import SightRules
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError
from evaltool.perception.frame_recognition import FrameRecognitionConfig

#: relations the rules treat alike (``reach``); others are ``turn``, ``past``, ``between``, ``stop``
_PAST = frozenset({"past", "by", "along", "beyond"})
_STOP_WORDS = re.compile(r"\b(stop|wait|halt|pause|stand|stay|end|finish)\w*\b")


@dataclass(frozen=True)
class LanguageRulesConfig:
    """Attributes:
    reach_radius: a landmark counts as reached within this plane distance of its centre (m).
    pass_radius: a landmark counts as passed once the agent came this close to its centre (m).
    stop_radius: stop within this plane distance of the final landmark's centre (m).
    min_gain: a candidate must bring the agent this much closer to a target to be worth going to;
        with none that close, the target counts as reached (m).
    visited_penalty: added to the distance of a visited candidate when choosing (m).
    turn_min_lateral: a turn candidate must lie at least this far to the named side (m, egocentric).
    ahead_weight: exploration cost = distance * (1 + ahead_weight * (1 - cos(bearing))) (unitless).
    explore_min_distance: frontiers nearer than this are skipped while farther ones exist (m): a
        frontier at the agent's feet is the edge of what it has not turned to see yet.
    patience: decisions a sub-goal (not the last) may spend exploring for a landmark never found
        before it is taken as passed unseen and completed (count; 0 = wait for it forever).
    recognition: the frame-recognition stand-in's settings (``enabled: false``: no sightings, the
        rules then see landmarks only through M_S).
    near_size: a landmark seen in the latest frame of E_t covering at least this share of the image
        (0-1) and within ``centred_deg`` of straight ahead (degrees) is near: reached by sight.
    centred_deg: see ``near_size`` (degrees).
    approach_deg: to approach a landmark seen, a candidate must lie within this bearing of it (degrees).
    approach_step: the cost of a candidate's distance against its bearing off the sighting when
        approaching (rad per m: nearer candidates, so that the agent looks again sooner).
    """

    reach_radius: float = 1.5
    pass_radius: float = 2.0
    stop_radius: float = 1.5
    min_gain: float = 0.5
    visited_penalty: float = 2.0
    turn_min_lateral: float = 0.5
    ahead_weight: float = 0.5
    explore_min_distance: float = 1.0
    patience: int = 0
    recognition: FrameRecognitionConfig = field(default_factory=FrameRecognitionConfig)
    near_size: float = 0.04
    centred_deg: float = 20.0
    approach_deg: float = 45.0
    approach_step: float = 0.2

    def __post_init__(self):
        if not 0.0 < self.near_size <= 1.0:
            raise ConfigError(f"near_size = {self.near_size!r}: expected a share of the image in (0, 1]")
        if self.approach_step < 0:
            raise ConfigError(f"approach_step = {self.approach_step!r}: expected >= 0 (rad per m)")
        for name in ("centred_deg", "approach_deg"):
            if not 0.0 < getattr(self, name) <= 180.0:
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected degrees in (0, 180]")
        for name in ("reach_radius", "pass_radius", "stop_radius", "min_gain", "turn_min_lateral"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected > 0 m")
        if self.patience < 0:
            raise ConfigError(f"patience = {self.patience!r}: expected a count of decisions >= 0")
        if self.visited_penalty < 0 or self.ahead_weight < 0 or self.explore_min_distance < 0:
            raise ConfigError(f"visited_penalty = {self.visited_penalty!r}, ahead_weight = {self.ahead_weight!r}, "
                              f"explore_min_distance = {self.explore_min_distance!r}: expected >= 0")


@dataclass(frozen=True)
class Landmark:
    """A landmark memory entry as the rules use it: its label and plane centre (2,) (m)."""

    label: str
    plane: np.ndarray


def landmarks_of(state) -> list[Landmark]:
    """M_S entries of an agent-state view (``label`` and a Habitat ``center`` each; or plane ``plane``)."""
    out = []
    for e in getattr(state, "landmarks", ()) or ():
        label = str(getattr(e, "label", "")).lower()
        plane = getattr(e, "plane", None)
        if plane is None:
            c = getattr(e, "center", getattr(e, "centre", None))
            if c is None:
                continue
            plane = habitat_to_plane(np.asarray(c, dtype=float))
        out.append(Landmark(label, np.asarray(plane, dtype=float).reshape(2)))
    return out


def intent(sub, last: bool) -> str:
    """``turn``, ``past``, ``between``, ``stop`` or ``reach`` for a sub-goal (its relation, verb,
    direction, else its words); the last sub-goal of an instruction always ends in ``stop``."""
    rel = (getattr(sub, "relation", None) or "").lower()
    verb = (getattr(sub, "verb", None) or "").lower()
    direction = (getattr(sub, "direction", None) or "").lower()
    text = str(getattr(sub, "text", "")).lower()
    if last:
        return "stop"
    if verb in ("stop", "wait", "halt", "pause") or (not verb and _STOP_WORDS.search(text)):
        return "stop"
    if direction in ("left", "right") and (verb == "turn" or verb in ("take", "make", "veer", "bear", "go") or "turn" in text):
        return "turn"
    if rel == "between" or rel == "in between":
        return "between"
    if rel in _PAST or verb == "pass":
        return "past"
    return "reach"


def _match(labels, memory: list[Landmark], agent: np.ndarray) -> list[Landmark]:
    """For each label (in order), the nearest entry whose label equals it or contains/is contained by it."""
    out = []
    for lab in labels:
        lab = str(lab).lower()
        hits = [m for m in memory if m.label == lab] or [
            m for m in memory if m.label and (lab in m.label or m.label in lab)]
        if hits:
            out.append(min(hits, key=lambda m: float(np.hypot(*(m.plane - agent)))))
    return out


class RuleFollower(SightRules):
    """The rules over plain data (no loop types), for one episode; :class:`LanguageRulesMaker` feeds it."""

    def __init__(self, cfg: LanguageRulesConfig):
        super().__init__(cfg)
        self.closest: dict[int, float] = {}  # sub-goal index -> closest approach to its landmark (m)
        self.searching: dict[int, int] = {}  # sub-goal index -> decisions spent looking for its landmark
        self.reached = -1  # whole-instruction mode: index of the latest-named label reached so far

    # --- one decision ---------------------------------------------------------------------------
    def along_route(self, labels, memory: list[Landmark], agent, heading, cands, sightings=None) -> Decision:
        """Whole-instruction mode: ``labels`` in route order (see the module)."""
        final = len(labels) - 1
        known = [(k, hit[0]) for k, lab in enumerate(labels) if k > self.reached
                 for hit in [_match((lab,), memory, agent)] if hit]
        tag = f"whole instruction ({len(labels)} landmarks)"
        seen = [(k, hit) for k, lab in enumerate(labels) if k > max(self.reached, known[-1][0] if known else -1)
                for hit in [self.sighted((lab,), sightings)] if hit is not None]
        if seen:  # a later landmark than any M_S holds is in view
            k, hit = seen[-1]
            d = self.by_sight("stop" if k == final else "reach", None, hit, f"{tag}, landmark {k + 1}/{final + 1}",
                              False, agent, heading, cands)
            if self.near(hit) and k < final:
                self.reached = k
            return d
        if not known:
            c, why = self.explore(agent, heading, cands)
            if c is None:
                return Decision(None, stop=True, rationale=f"{tag}: no landmark ahead in memory and nothing left to explore: stop")
            return Decision(c.id, rationale=f"{tag}: no landmark ahead in memory; {why}")
        k, mark = known[-1]
        here = float(np.hypot(*(mark.plane - agent)))
        best, gain = self._toward(mark.plane, agent, cands)
        stuck = best is None or gain < self.cfg.min_gain
        where = f"landmark {k + 1}/{final + 1} {mark.label} {here:.1f} m away"
        if k == final:
            if here <= self.cfg.stop_radius or stuck:
                reason = "within stop radius" if here <= self.cfg.stop_radius else "no candidate gets closer"
                return Decision(None, stop=True, rationale=f"{tag}: last {where}, {reason}: stop")
            return Decision(best.id, rationale=f"{tag}: last {where}; candidate {best.id} gets {gain:.1f} m closer")
        if here <= self.cfg.reach_radius or stuck:
            self.reached = k
            c, why = self.explore(agent, heading, cands)
            if c is None:
                return Decision(None, stop=True, rationale=f"{tag}: at {where}, nothing left to explore: stop")
            return Decision(c.id, rationale=f"{tag}: at {where}, reached; {why}")
        return Decision(best.id, rationale=f"{tag}: {where}; candidate {best.id} gets {gain:.1f} m closer")

    def _unknown(self, sub_goals, i: int, tracked: bool, kind: str, tag: str, memory: list[Landmark], agent,
                 heading, cands, sightings) -> Decision:
        """One decision on sub-goal ``i`` whose landmark M_S does not hold: by sight, passed unseen, or explore."""
        n, sub, done = len(sub_goals), sub_goals[i], tracked
        labels = tuple(getattr(sub, "landmarks", ()) or ())
        if tracked and i + 1 < n and not labels:  # a sub-goal without any landmark: move on
            c, why = self.explore(agent, heading, cands)
            return Decision(None if c is None else c.id, rationale=f"{tag}: nothing to look for; {why}",
                            subinstruction_complete=done)
        next_labels = tuple(getattr(sub_goals[i + 1], "landmarks", ()) or ()) if tracked and i + 1 < n else ()
        seen = self.sighted(labels, sightings)
        if seen is not None:  # not in M_S, but in view
            def onward():  # once it is done: toward the next landmark, known or in view
                nxt = _match(next_labels, memory, agent)
                if nxt:
                    return self._toward(nxt[0].plane, agent, cands)[0]
                nxt_seen = self.sighted(next_labels, sightings)
                return None if nxt_seen is None else self.facing(nxt_seen, agent, heading, cands)

            return self.by_sight(kind, getattr(sub, "direction", None), seen, tag, done, agent, heading, cands, onward)
        if _match(next_labels, memory, agent) or self.sighted(next_labels, sightings) is not None:
            # the next landmark is already known or in view: the current step was passed unseen
            return Decision(None, rationale=f"{tag}: landmark not seen, the next one is known: complete",
                            subinstruction_complete=True)
        self.searching[i] = self.searching.get(i, 0) + 1
        if tracked and i + 1 < n and self.cfg.patience and self.searching[i] > self.cfg.patience:
            c, why = self.explore(agent, heading, cands)
            return Decision(None if c is None else c.id, subinstruction_complete=True,
                            rationale=f"{tag}: landmark not found in {self.cfg.patience} decisions: taken as passed; {why}")
        c, why = self.explore(agent, heading, cands)
        if c is None and kind == "stop":
            return Decision(None, stop=True, rationale=f"{tag}: landmark never found and nothing left to explore: stop")
        return Decision(None if c is None else c.id, rationale=f"{tag}: landmark not in memory; {why}")

    def decide(self, sub_goals, active: int | None, memory: list[Landmark], agent, heading, cands,
               whole: bool = False, sightings=None) -> Decision:
        """``active``: index of the active sub-goal (``None``: progress unknown; ``len`` = all done);
        ``whole``: the one sub-goal is the whole instruction (``full`` mode), its labels in route order;
        ``sightings``: the frame-recognition stand-in's sightings in E_t (``DecisionContext.sightings``)."""
        agent = np.asarray(agent, dtype=float)
        n = len(sub_goals)
        if whole and n == 1 and getattr(sub_goals[0], "landmarks", ()):
            return self.along_route(tuple(sub_goals[0].landmarks), memory, agent, heading, cands, sightings)
        if n == 0:
            c, why = self.explore(agent, heading, cands)
            return Decision(None if c is None else c.id, stop=c is None, rationale=f"no sub-goals; {why}")
        tracked = active is not None
        i = n - 1 if active is None else int(active)
        if i >= n:
            return Decision(None, stop=True, rationale="every sub-goal is complete: stop")
        sub = sub_goals[i]
        kind = intent(sub, last=(i == n - 1))
        labels = tuple(getattr(sub, "landmarks", ()) or ())
        found = _match(labels, memory, agent)
        tag = f"sub-goal {i + 1}/{n} ({kind}{', ' + sub.direction if kind == 'turn' else ''}: {', '.join(labels) or 'no landmark'})"
        done = tracked  # completion flags only make sense when progress is tracked

        if not found:
            return self._unknown(sub_goals, i, tracked, kind, tag, memory, agent, heading, cands, sightings)

        target = found[0].plane if kind != "between" else np.mean([f.plane for f in found], axis=0)
        here = float(np.hypot(*(target - agent)))
        self.closest[i] = min(self.closest.get(i, math.inf), here)
        best, gain = self._toward(target, agent, cands)
        stuck = best is None or gain < self.cfg.min_gain
        where = f"landmark {found[0].label} {here:.1f} m away"

        if kind == "stop":
            if here <= self.cfg.stop_radius or stuck:
                reason = "within stop radius" if here <= self.cfg.stop_radius else "no candidate gets closer"
                return Decision(None, stop=True, rationale=f"{tag}: {where}, {reason}: stop", subinstruction_complete=done)
            return Decision(best.id, rationale=f"{tag}: {where}; candidate {best.id} gets {gain:.1f} m closer")
        if kind == "turn":
            if here <= self.cfg.reach_radius or stuck:
                side = self._side(sub.direction, agent, heading, [c for c in cands if c is not best or not stuck] or cands)
                if side is not None:
                    return Decision(side.id, rationale=f"{tag}: at {found[0].label}; turn {sub.direction} to candidate {side.id}",
                                    subinstruction_complete=done)
                c, why = self.explore(agent, heading, cands)
                return Decision(None if c is None else c.id, subinstruction_complete=done,
                                rationale=f"{tag}: at {found[0].label}, no candidate to the {sub.direction}; {why}")
            return Decision(best.id, rationale=f"{tag}: {where}; candidate {best.id} gets {gain:.1f} m closer")
        radius = self.cfg.pass_radius if kind == "past" else self.cfg.reach_radius
        if self.closest[i] <= radius or stuck:
            c, why = (best, "") if not stuck else self.explore(agent, heading, cands)
            if tracked and i + 1 < n:
                nxt = _match(tuple(getattr(sub_goals[i + 1], "landmarks", ()) or ()), memory, agent)
                if nxt:
                    c, g = self._toward(nxt[0].plane, agent, cands)
                    why = f"toward the next landmark {nxt[0].label}"
            return Decision(None if c is None else c.id, subinstruction_complete=done,
                            rationale=f"{tag}: {where}, {kind} done; {why or 'on'}")
        return Decision(best.id, rationale=f"{tag}: {where}; candidate {best.id} gets {gain:.1f} m closer")


@DECISION_MAKERS.register("language-rules")
class LanguageRulesMaker(DecisionMaker):
    """Rules over the instruction manager's sub-goals, progress, M_S and the candidates (see the module)."""

    name = "language-rules"
    Config = LanguageRulesConfig
    privileged = False
    stand_ins = ("decision maker: language-rules (rules over the instruction manager's sub-goals, progress, "
                 "landmark memory and the frame-recognition sightings; reads no image) instead of a VLM",)

    @classmethod
    def recognition(cls, config: LanguageRulesConfig) -> FrameRecognitionConfig | None:
        """The rules read the frame-recognition stand-in's sightings, unless ``recognition.enabled`` is off."""
        return config.recognition if config.recognition.enabled else None

    def reset(self, task) -> None:
        self._rules = RuleFollower(self.config)

    def _inputs(self, ctx: DecisionContext):
        task, state = getattr(ctx, "task", None), getattr(ctx, "state", None)
        subs = tuple(getattr(task, "sub_goals", ()) or ())
        progress = getattr(state, "progress", None)
        active = None if progress is None else int(progress.active)
        return subs, active, landmarks_of(state)

    def decide(self, ctx: DecisionContext) -> Decision:
        if not hasattr(self, "_rules"):
            self.reset(getattr(ctx, "task", None))
        subs, active, memory = self._inputs(ctx)
        return self._rules.decide(subs, active, memory, ctx.agent_plane, ctx.heading, list(ctx.candidates),
                                  whole=self._whole(ctx), sightings=getattr(ctx, "sightings", ()))

    @staticmethod
    def _whole(ctx: DecisionContext) -> bool:
        return getattr(getattr(ctx, "task", None), "mode", None) == "full"

    def check_stop(self, ctx: DecisionContext) -> str | None:
        """Stop on the way when the final sub-goal's landmark (in ``full`` mode: the instruction's
        last-named landmark) is within ``stop_radius``."""
        subs, active, memory = self._inputs(ctx)
        if not subs or (active is not None and active != len(subs) - 1):
            return None
        labels = tuple(getattr(subs[-1], "landmarks", ()) or ())
        if self._whole(ctx):
            labels = labels[-1:]
        found = _match(labels, memory, np.asarray(ctx.agent_plane, dtype=float))
        if found:
            d = float(np.hypot(*(found[0].plane - np.asarray(ctx.agent_plane, dtype=float))))
            if d <= self.config.stop_radius:
                return f"final landmark {found[0].label} {d:.1f} m away (within {self.config.stop_radius:g} m): stop"
            return None
        if not hasattr(self, "_rules"):
            self.reset(getattr(ctx, "task", None))
        seen = self._rules.sighted(labels, getattr(ctx, "sightings", ()))
        if seen is not None and self._rules.near(seen):
            return f"final landmark {RuleFollower.describe(seen)}: near: stop"
        return None
