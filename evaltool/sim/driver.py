"""Driving the agent to a waypoint with discrete actions (what a planner's executor calls).

At every decision the geodesic path from the agent to the waypoint is looked up (the waypoint's
distance field is cached on the map), the farthest path corner in straight view is the local
target, and the agent turns toward it when the heading error exceeds half a turn, else moves
forward. It stops when within ``tolerance`` of the waypoint, when a forward step would no longer get
closer, after ``max_actions`` actions, after three collisions in a row without progress, or when the
episode ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.pose import habitat_to_plane, wrap_angle
from evaltool.sim.geodesic import shortest_path
from evaltool.sim.motion import advance

#: collisions in a row without moving after which the driver gives up
MAX_STUCK = 3


@dataclass(frozen=True)
class GotoResult:
    """Outcome of a drive: reached within tolerance, actions taken, final plane distance (m)."""

    reached: bool
    actions: int
    distance: float


def _local_target(env, waypoint_plane: np.ndarray, waypoint_habitat: np.ndarray) -> np.ndarray:
    path = habitat_to_plane(shortest_path(env.navmap, env.position, waypoint_habitat))
    path[-1] = waypoint_plane
    here = env.plane_position
    far = path[1:][np.linalg.norm(path[1:] - here, axis=1) > env.navmap.frame.resolution]
    if len(far) == 0:
        return waypoint_plane
    target = far[0]
    for corner in far:  # a path has few corners; each check is one vectorized segment test
        if np.linalg.norm(advance(env.navmap, here, corner) - corner) > 1e-9:
            break
        target = corner
    return target


def drive_to(env, waypoint_habitat, tolerance: float | None = None, max_actions: int | None = None) -> GotoResult:
    """Drive ``env``'s agent toward ``waypoint_habitat``; a non-navigable waypoint is replaced by
    the nearest navigable cell centre. Default tolerance: half a forward step."""
    preset = env.preset
    tol = preset.forward_step / 2 if tolerance is None else float(tolerance)
    waypoint = np.asarray(waypoint_habitat, dtype=float).reshape(3)
    if not bool(env.navmap.is_navigable(waypoint)):
        waypoint = env.navmap.snap(waypoint)
    goal = habitat_to_plane(waypoint)
    budget = math.inf if max_actions is None else int(max_actions)
    taken, stuck = 0, 0
    while not env.done and taken < budget:
        here = env.plane_position
        dist = float(np.linalg.norm(goal - here))
        if dist <= tol:
            break
        target = _local_target(env, goal, waypoint)
        error = wrap_angle(math.atan2(target[1] - here[1], target[0] - here[0]) - env.heading)
        if abs(error) > preset.turn_angle / 2:
            env.act(Action.LEFT if error > 0 else Action.RIGHT)
        else:
            ahead = here + preset.forward_step * np.array([math.cos(env.heading), math.sin(env.heading)])
            final_leg = np.allclose(target, goal)
            if final_leg and np.linalg.norm(goal - ahead) >= dist:
                break
            env.act(Action.FORWARD)
            moved = float(np.linalg.norm(env.plane_position - here))
            stuck = stuck + 1 if moved < 1e-6 else 0
            if stuck >= MAX_STUCK:
                taken += 1
                break
        taken += 1
    final = float(np.linalg.norm(goal - env.plane_position))
    return GotoResult(reached=final <= tol, actions=taken, distance=final)
