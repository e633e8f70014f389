"""Driving the agent to a waypoint with discrete actions (what a planner's executor calls).

The agent can only move along the headings its turns reach (current heading + k * turn angle), so
the driver plans over exactly those: at every decision it scores each reachable heading by the
geodesic distance to the waypoint (its cached distance field) at the end of one forward step, keeping
only steps whose whole segment is navigable, plus :data:`TURN_PENALTY` per turn needed. It then turns
toward the best heading (the shorter way round) or, when already facing it, moves forward. Where no
collision-free step gets closer (coarse turns beside an obstacle), up to :data:`MAX_ESCAPES` steps in
a row may go to cells not visited yet. It stops within ``tolerance`` of the waypoint, when no step
is left, after ``max_actions`` actions, or when the episode ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.pose import habitat_to_plane, plane_to_habitat
from evaltool.sim.geodesic import distances_to_goal
from evaltool.sim.motion import segment_samples

#: metres of geodesic progress one turn is worth (ties go to fewer turns)
TURN_PENALTY = 0.01
#: a step must bring the agent this much closer (m) to count as progress
MIN_PROGRESS = 1e-3
#: forward steps in a row that may not get closer (into cells not visited yet), to leave a pocket
MAX_ESCAPES = 4


@dataclass(frozen=True)
class GotoResult:
    """Outcome of a drive: reached within tolerance, actions taken, final plane distance (m)."""

    reached: bool
    actions: int
    distance: float


def _best_turns(env, waypoint: np.ndarray, escape: bool = False, avoid: frozenset = frozenset()) -> int | None:
    """Signed number of turns (+ left) to the best heading for the next step; None: no progress.
    With ``escape``, steps that do not get closer count too, except into cells in ``avoid``."""
    preset, navmap = env.preset, env.navmap
    n = max(1, round(2 * math.pi / preset.turn_angle))
    k = np.arange(n)
    k = np.where(k > n // 2, k - n, k)  # signed turns, the shorter way round
    headings = env.heading + k * preset.turn_angle
    here = env.plane_position
    ends = here + preset.forward_step * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    samples = segment_samples(preset.forward_step, navmap.frame.resolution)
    t = np.arange(1, samples + 1) / samples
    segment = here[None, None] + t[None, :, None] * (ends - here)[:, None, :]
    free = navmap.is_navigable_plane(segment).all(axis=1)
    height = navmap.floor_height
    now = distances_to_goal(navmap, plane_to_habitat(here, height), waypoint)[0]
    after = distances_to_goal(navmap, plane_to_habitat(ends, height), waypoint)
    ok = free & (after < now - MIN_PROGRESS)
    if escape:
        cells = navmap.frame.to_cell(ends)
        fresh = np.array([(int(r), int(c)) not in avoid for r, c in cells])
        ok = free & fresh & np.isfinite(after)
    score = np.where(ok, after + TURN_PENALTY * np.abs(k), np.inf)
    if not np.isfinite(score).any():
        return None
    return int(k[int(np.argmin(score))])


def drive_to(env, waypoint_habitat, tolerance: float | None = None, max_actions: int | None = None) -> GotoResult:
    """Drive ``env``'s agent toward ``waypoint_habitat`` (a non-navigable waypoint is replaced by the
    nearest navigable cell centre); every action is recorded. Default tolerance: half a forward step."""
    tol = env.preset.forward_step / 2 if tolerance is None else float(tolerance)
    waypoint = np.asarray(waypoint_habitat, dtype=float).reshape(3)
    if not bool(env.navmap.is_navigable(waypoint)):
        waypoint = env.navmap.snap(waypoint)
    goal = habitat_to_plane(waypoint)
    budget = math.inf if max_actions is None else int(max_actions)
    taken, escapes = 0, 0
    visited: set = set()
    while not env.done and taken < budget:
        if float(np.linalg.norm(goal - env.plane_position)) <= tol:
            break
        r, c = env.navmap.frame.to_cell(env.plane_position)
        visited.add((int(r), int(c)))
        turns = progress = _best_turns(env, waypoint)
        if turns is None and escapes < MAX_ESCAPES:
            turns = _best_turns(env, waypoint, escape=True, avoid=frozenset(visited))
        if turns is None:
            break
        if turns == 0:
            escapes = escapes + 1 if progress is None else 0
        env.act(Action.FORWARD if turns == 0 else Action.LEFT if turns > 0 else Action.RIGHT)
        taken += 1
    final = float(np.linalg.norm(goal - env.plane_position))
    return GotoResult(reached=final <= tol, actions=taken, distance=final)
