"""The moves of the ``language-rules`` decision maker (:mod:`evaltool.agent.language_rules`): choosing
among candidates (toward a point, exploring, to a side), and following a landmark by sight, from the
sightings of the frame-recognition stand-in (:mod:`evaltool.perception.frame_recognition`)."""

from __future__ import annotations

import math

import numpy as np

from evaltool.agent.decision import Decision
from evaltool.geometry.egocentric import to_egocentric
from evaltool.perception.frame_recognition import Sighting


class CandidateRules:
    """Choosing among candidates, under a :class:`~evaltool.agent.language_rules.LanguageRulesConfig` ``cfg``."""

    def __init__(self, cfg):
        self.cfg = cfg

    def _toward(self, target: np.ndarray, agent: np.ndarray, cands) -> tuple[object | None, float]:
        """The candidate nearest ``target`` (visited ones penalised) and how much closer it gets (m)."""
        if not cands:
            return None, 0.0
        here = float(np.hypot(*(target - agent)))
        cost = [float(np.hypot(*(c.plane - target))) + (self.cfg.visited_penalty if c.visited else 0.0) for c in cands]
        best = cands[int(np.argmin(cost))]
        return best, here - float(np.hypot(*(best.plane - target)))

    def explore(self, agent, heading, cands) -> tuple[object | None, str]:
        fresh = [c for c in cands if not c.visited]
        frontiers = [c for c in fresh if c.kind.value == "frontier"]
        far = [c for c in frontiers if float(np.hypot(*(c.plane - agent))) >= self.cfg.explore_min_distance]
        frontiers = far or frontiers
        pool = frontiers or [c for c in fresh if c.kind.value == "local-front"] or fresh
        if not pool:
            return None, "no unvisited candidate to explore"
        ego = to_egocentric(np.stack([c.plane for c in pool]), agent, heading)
        dist = np.hypot(ego[:, 0], ego[:, 1])
        cos = np.where(dist > 1e-9, ego[:, 0] / np.maximum(dist, 1e-9), 1.0)
        cost = dist * (1.0 + self.cfg.ahead_weight * (1.0 - cos))
        best = pool[int(np.argmin(cost))]
        return best, f"explore: {best.kind.value} {best.id} ({float(dist[int(np.argmin(cost))]):.1f} m)"

    def _side(self, side: str, agent, heading, cands):
        sign = 1.0 if side == "left" else -1.0
        if not cands:
            return None
        ego = to_egocentric(np.stack([c.plane for c in cands]), agent, heading)
        lateral = sign * ego[:, 1] - np.where([c.visited for c in cands], self.cfg.visited_penalty, 0.0)
        i = int(np.argmax(lateral))
        return cands[i] if lateral[i] >= self.cfg.turn_min_lateral else None


class SightRules(CandidateRules):
    """Following a landmark M_S does not hold but E_t shows (the rules' sightings)."""

    @staticmethod
    def sighted(labels, sightings) -> Sighting | None:
        """Of the first of ``labels`` (in order) that E_t shows: its largest sighting in the latest
        frame that shows it; ``None`` when none is seen (``sightings``: the context's, or none)."""
        seen = tuple(sightings or ())
        for lab in labels if seen else ():
            hits = [x for x in seen if x.label == str(lab).lower()]
            if hits:
                return min(hits, key=lambda x: (x.age, -x.size))
        return None

    def near(self, seen: Sighting) -> bool:
        """Reached by sight: in the latest frame, large (``near_size``) and centred (``centred_deg``)."""
        return seen.age == 0 and seen.size >= self.cfg.near_size and abs(seen.bearing) <= math.radians(self.cfg.centred_deg)

    @staticmethod
    def describe(seen: Sighting) -> str:
        deg = math.degrees(seen.bearing)
        side = "ahead" if abs(deg) < 0.5 else f"{abs(deg):.0f} deg {'left' if deg > 0 else 'right'}"
        return f"{seen.label} seen {side}, {100 * seen.size:.1f} % of the image" + (f" ({seen.age} frames ago)" if seen.age else "")

    def facing(self, seen: Sighting, agent, heading, cands):
        """The candidate toward a sighting: the least bearing off it plus ``approach_step`` per metre
        (short steps, looking again after each), within ``approach_deg``; visited ones count
        ``approach_deg`` worse; ones nearer than ``explore_min_distance`` only when no other."""
        if not cands:
            return None
        ego = to_egocentric(np.stack([c.plane for c in cands]), agent, heading)
        dist = np.hypot(ego[:, 0], ego[:, 1])
        off = np.abs(np.angle(np.exp(1j * (np.arctan2(ego[:, 1], ego[:, 0]) - seen.bearing))))
        cone = math.radians(self.cfg.approach_deg)
        cost = (off + self.cfg.approach_step * dist + np.where([c.visited for c in cands], cone, 0.0)
                + np.where(dist < self.cfg.explore_min_distance, 2 * cone, 0.0))
        cost[(off > cone) | (dist < 1e-6)] = np.inf
        i = int(np.argmin(cost))
        return cands[i] if np.isfinite(cost[i]) else None

    def by_sight(self, kind: str, direction, seen: Sighting, tag: str, done: bool, agent, heading, cands,
                 onward=None) -> Decision:
        """One decision on a landmark M_S does not hold but E_t shows (see the module); ``onward()``:
        the candidate to take once a ``reach``/``past``/``between`` sub-goal is done (``None``: explore)."""
        what = self.describe(seen)
        if self.near(seen):
            if kind == "stop":
                return Decision(None, stop=True, rationale=f"{tag}: {what}: near: stop", subinstruction_complete=done)
            if kind == "turn":
                side = self._side(direction, agent, heading, cands)
                if side is not None:
                    return Decision(side.id, rationale=f"{tag}: {what}: near; turn {direction} to candidate {side.id}",
                                    subinstruction_complete=done)
            c, why = (onward() if onward is not None and kind != "turn" else None), "toward the next landmark"
            if c is None:
                c, why = self.explore(agent, heading, cands)
            return Decision(None if c is None else c.id, subinstruction_complete=done, rationale=f"{tag}: {what}: near, {kind} done; {why}")
        c = self.facing(seen, agent, heading, cands)
        if c is None:
            c, why = self.explore(agent, heading, cands)
            return Decision(None if c is None else c.id, rationale=f"{tag}: {what}, no candidate toward it; {why}")
        return Decision(c.id, rationale=f"{tag}: {what}; candidate {c.id} toward it")
