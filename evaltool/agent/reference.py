"""``reference``: a stand-in that knows the goal and drives the shortest geodesic path to it.

Privileged: it reads the ground truth through the :class:`~evaltool.agent.truth.GroundTruth` handle
only. It takes the simulator's shortest path to the nearest goal (:meth:`GroundTruth.goal_path`),
drops every corner that a straight navigable segment can skip (:meth:`GroundTruth.is_navigable_plane`),
drives through the remaining waypoints with ``SimEnv.goto`` and calls STOP on arrival. It is the
upper bound of the executor on a scene, not an agent: it never looks at an observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaltool.agent.policy import POLICIES, EpisodeHooks, EpisodeOutcome, Policy
from evaltool.agent.truth import GroundTruth
from evaltool.data.actions import Action
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError


@dataclass(frozen=True)
class ReferenceConfig:
    """Attributes:
    waypoint_tolerance: an intermediate waypoint counts as passed within this distance (m).
    goal_tolerance: the goal counts as reached within this distance (m); ``None``: half a forward step.
    sample_step: spacing (m) of the points that test a straight segment for navigability.
    """

    waypoint_tolerance: float = 0.5
    goal_tolerance: float | None = None
    sample_step: float = 0.02

    def __post_init__(self):
        if not self.waypoint_tolerance > 0 or not self.sample_step > 0:
            raise ConfigError(f"reference policy: tolerances and sample_step must be > 0 m, got {self}")


def segment_clear(navmap, a_plane: np.ndarray, b_plane: np.ndarray, step: float) -> bool:
    """Whether the straight plane segment a-b stays on navigable cells (sampled every ``step`` m);
    ``navmap``: anything with ``is_navigable_plane`` (the truth handle, a ``NavigableMap``)."""
    n = max(2, math.ceil(float(np.linalg.norm(b_plane - a_plane)) / step) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool(navmap.is_navigable_plane(a_plane + t * (b_plane - a_plane)).all())


def simplify_waypoints(navmap, path_habitat: np.ndarray, step: float = 0.02) -> np.ndarray:
    """The path's points without those a straight navigable segment skips (greedy line of sight);
    the first point (the start) is dropped, the last (the goal) kept."""
    pts = np.asarray(path_habitat, dtype=float)
    plane = habitat_to_plane(pts)
    out, i = [], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not segment_clear(navmap, plane[i], plane[j], step):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out, dtype=float).reshape(-1, 3)


@POLICIES.register("reference")
class ReferencePolicy(Policy):
    name = "reference"
    Config = ReferenceConfig
    privileged = True

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return ("policy: reference (knows the goal; drives the simulator's shortest geodesic path with SimEnv.goto "
                "and stops on arrival): the executor's upper bound, not an agent",)

    def describe(self) -> dict:
        return {**super().describe(), "semantic_scope": "none"}

    def run_episode(self, env, hooks: EpisodeHooks, truth: GroundTruth | None = None) -> EpisodeOutcome:
        """``truth``: the episode's handle (built from ``env`` when omitted); its path and distances."""
        truth = truth if truth is not None else GroundTruth.from_env(env)
        if truth is None:
            raise ConfigError("policy reference needs the simulator's ground truth, which this environment does not have")
        env.reset()
        here = env.position
        waypoints = simplify_waypoints(truth, truth.goal_path(here), self.config.sample_step)
        missed = 0
        for k, wp in enumerate(waypoints):
            last = k == len(waypoints) - 1
            tol = self.config.goal_tolerance if last else self.config.waypoint_tolerance
            result = env.goto(wp, tolerance=tol)
            missed += int(not result.reached)
            if env.done:
                break
        stats = {"waypoints": len(waypoints), "missed_waypoints": missed, "start_distance": float(truth.goal_distance(here)[0])}
        if env.done:
            return EpisodeOutcome("step-limit", 0, stats)
        env.act(Action.STOP)
        return EpisodeOutcome("stop", 0, stats)
