"""Ground truth of a route: the simulator's shortest-path follower (:func:`evaltool.sim.driver.drive_to`)
drives the agent through the route's waypoints with VLN-CE's discrete actions, then STOP.

The gt file takes the VLN-CE form: ``locations`` = the start plus the position after every FORWARD
(0.25 m apart), ``actions`` = every action id ending in 0 (STOP), ``forward_steps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.episode import Episode, Goal, Instruction
from evaltool.data.pose import heading_to_quaternion, plane_to_habitat
from evaltool.datasets.routes import Rejection, Route
from evaltool.scenes.scene import Scene
from evaltool.sim.env import SimEnv
from evaltool.sim.geodesic import distances_to_goal
from evaltool.sim.motion import try_move
from evaltool.sim.navigable import NavigableMap


@dataclass(frozen=True)
class FollowedRoute:
    """The follower's run: gt arrays plus the dense path with headings for the instruction writer."""

    locations: np.ndarray  # (L, 3) start + one per FORWARD
    actions: list[int]  # ends in 0
    headings: np.ndarray  # (L,) heading after each forward step (rad)
    final_distance: float  # plane distance (m) from the last location to the goal


def follow_route(
    scene: Scene,
    navmap: NavigableMap,
    route: Route,
    preset,
    *,
    renderer=None,
    via_tolerance: float = 0.5,
    goal_tolerance: float = 0.3,
    max_actions: int = 480,
    max_recoveries: int = 8,
) -> FollowedRoute | Rejection:
    """Drive the route; a :class:`Rejection` when the follower does not reach the goal.

    When ``drive_to`` gives up short of a waypoint (it can stall against an obstacle after three
    blocked forward steps, often without sliding), :func:`_unstick` turns to the free heading that
    gains most geodesic progress and steps once, then driving resumes (``max_recoveries`` times).
    """
    probe = Episode(
        episode_id="follower",
        scene_id=scene.scene_id,
        start_position=route.start,
        start_rotation=heading_to_quaternion(route.heading),
        goals=(Goal(route.goal, 3.0),),
        instruction=Instruction(""),
        reference_path=np.stack([route.start, *route.waypoints]),
    )
    env = SimEnv(scene, probe, preset, navmap=navmap, renderer=renderer, max_steps=max_actions + 1)
    env.reset()  # renders one frame (the renderer is shared across a scene's episodes)
    for i, waypoint in enumerate(route.waypoints):
        last = i == len(route.waypoints) - 1
        if env.num_actions >= max_actions:
            return Rejection("follower ran out of actions")
        tol = preset.forward_step / 2 if last else via_tolerance
        for _ in range(max_recoveries + 1):
            if env.goto(waypoint, tolerance=tol, max_actions=max_actions - env.num_actions).reached:
                break
            if env.num_actions >= max_actions - 2 or not _unstick(env, waypoint):
                break
    final = float(np.linalg.norm(env.plane_position - np.array([-route.goal[2], -route.goal[0]])))
    if final > goal_tolerance:
        return Rejection("follower did not reach the goal")
    env.act(Action.STOP)
    traj = env.trajectory()
    acts = [int(a) for a in traj.extras["actions"][1:]]
    forward = np.flatnonzero(np.asarray(acts) == int(Action.FORWARD)) + 1  # record index after each forward
    keep = np.concatenate([[0], forward])
    return FollowedRoute(
        locations=np.round(traj.positions[keep], 6),
        actions=acts,
        headings=traj.headings[keep],
        final_distance=final,
    )



def _unstick(env, waypoint) -> bool:
    """Turn to the reachable heading whose forward step most reduces the geodesic distance to
    ``waypoint`` and take that step; False when no heading makes progress."""
    import math


    preset, here = env.preset, env.plane_position
    n = int(round(2 * math.pi / preset.turn_angle))
    turns = np.arange(-(n // 2), n - n // 2)
    headings = env.heading + turns * preset.turn_angle
    ends = []
    for h in headings:
        step = preset.forward_step * np.array([math.cos(h), math.sin(h)])
        end, _ = try_move(env.navmap, here, here + step, preset.allow_sliding)
        ends.append(end)
    ends = np.array(ends)
    height = float(env.position[1])
    dist = distances_to_goal(env.navmap, plane_to_habitat(ends, height), waypoint)
    now = float(distances_to_goal(env.navmap, env.position[None], waypoint)[0])
    moved = np.linalg.norm(ends - here, axis=1) > 1e-6
    gain = np.where(moved, now - dist, -np.inf)
    best = int(np.argmax(gain))
    if not np.isfinite(gain[best]) or gain[best] <= 0:
        return False
    k = int(turns[best])
    for _ in range(abs(k)):
        env.act(Action.LEFT if k > 0 else Action.RIGHT)
    env.act(Action.FORWARD)
    return True
