"""The privileged decision maker (a stand-in): it knows the goal and the simulator's distance field.

Each decision it picks the unvisited candidate with the smallest geodesic distance to the goal (all
candidates when every one is visited) and asks to stop once the agent's own geodesic distance is
below ``stop_radius``. With ``check_every_step`` the stop test also runs after every executed action,
so the agent stops where it passes the goal instead of walking on to the chosen candidate. It is
the upper bound of choosing well among the geometry's candidates, not an agent.

It also judges instruction progress from the truth: the active sub-goal is complete once the agent
is within ``progress_radius`` (plane distance) of one of its landmarks (the benchmark's gold landmark
objects of a queried category, else any scene object of that category), and at once when the sub-goal
names no landmark the scene has (it cannot be judged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionContext, DecisionMaker
from evaltool.data.pose import habitat_to_plane, plane_to_habitat
from evaltool.errors import ConfigError


@dataclass(frozen=True)
class OracleConfig:
    """Attributes:
    stop_radius: stop when the agent's geodesic distance to the goal is below this (m).
    check_every_step: also test the stop radius after every action of an execution (bool); else
        only at decisions.
    progress_radius: the active sub-goal is complete within this plane distance of its landmark (m).
    """

    stop_radius: float = 1.0
    check_every_step: bool = True
    progress_radius: float = 2.0

    def __post_init__(self):
        if not self.stop_radius > 0:
            raise ConfigError(f"stop_radius = {self.stop_radius!r}: expected > 0 m")
        if not self.progress_radius > 0:
            raise ConfigError(f"progress_radius = {self.progress_radius!r}: expected > 0 m")


def landmark_targets(truth, labels) -> np.ndarray:
    """Object ids a sub-goal's labels refer to: the gold landmarks of those categories, else every
    scene object of those categories (empty when the scene has none)."""
    wanted = {str(lab).lower() for lab in labels}
    gold = {i for k in range(len(truth.sub_instructions)) for i in truth.landmark_ids(k)
            if truth.has(i) and truth.category(i).lower() in wanted}
    if gold:
        return np.array(sorted(gold), dtype=np.int64)
    ids = [int(i) for i in truth.object_ids if truth.category(int(i)).lower() in wanted]
    return np.array(ids, dtype=np.int64)


def subgoal_complete(ctx: DecisionContext, radius: float) -> bool:
    """The truth's judgement of the active sub-goal (module docstring)."""
    state = ctx.state
    if state is None or state.progress is None or state.progress.done or not ctx.task.sub_goals:
        return False
    targets = landmark_targets(ctx.truth, ctx.task.sub_goals[state.progress.active].landmarks)
    if targets.size == 0:
        return True
    d = np.linalg.norm(habitat_to_plane(ctx.truth.centres(targets)) - np.asarray(ctx.agent_plane)[None], axis=1)
    return bool(d.min() <= radius)


def _agent_distance(ctx: DecisionContext) -> float:
    here = plane_to_habitat(ctx.agent_plane, ctx.omap.habitat_height())
    return float(ctx.truth.goal_distance(here.reshape(1, 3))[0])


@DECISION_MAKERS.register("oracle")
class OracleDecisionMaker(DecisionMaker):
    name = "oracle"
    Config = OracleConfig
    privileged = True
    stand_ins = ("decision maker: privileged oracle (geodesic distance to the goal from the simulator's "
                 "distance field) instead of a VLM",)

    def decide(self, ctx: DecisionContext) -> Decision:
        here = _agent_distance(ctx)
        if here < self.config.stop_radius:
            return Decision(None, stop=True, rationale=f"geodesic distance to goal {here:.2f} m < {self.config.stop_radius:g} m: stop")
        done = subgoal_complete(ctx, self.config.progress_radius)
        if not ctx.candidates:
            return Decision(None, rationale=f"no candidates; geodesic distance to goal {here:.2f} m",
                            subinstruction_complete=done)
        pool = [c for c in ctx.candidates if not c.visited] or list(ctx.candidates)
        dist = ctx.truth.goal_distance(np.stack([c.position for c in pool]))
        best = int(np.argmin(dist))
        chosen = pool[best]
        others = ", ".join(f"{c.id}:{d:.2f}" for c, d in zip(pool, dist, strict=True))
        return Decision(chosen.id, rationale=(
            f"candidate {chosen.id} ({chosen.kind.value}) is {dist[best]:.2f} m from the goal (geodesic), "
            f"agent {here:.2f} m; candidates id:m {others}"), subinstruction_complete=done)

    def check_stop(self, ctx: DecisionContext) -> str | None:
        if not self.config.check_every_step:
            return None
        here = _agent_distance(ctx)
        if here < self.config.stop_radius:
            return f"geodesic distance to goal {here:.2f} m < {self.config.stop_radius:g} m: stop"
        return None
