"""Execution: A* from the agent to a chosen candidate, then discrete actions or a ``goto`` sequence.

The follower plans on the navigable map (free, outside the inflation), re-plans when a map update
makes a cell of the remaining path impassable, and gives up with a recorded reason when the target
becomes unreachable, the agent stops moving, or the action budget runs out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.pose import plane_to_habitat, wrap_angle
from evaltool.geometry.astar import astar, line_clear, nearest_cell, simplify_path
from evaltool.geometry.config import FollowerConfig
from evaltool.geometry.obstacle_map import ObstacleMap

MOVING = "moving"
ARRIVED = "arrived"
UNREACHABLE = "unreachable"
STUCK = "stuck"
BUDGET = "budget"


@dataclass(frozen=True)
class Plan:
    """An A* result: ``cells`` (K, 2) and ``plane`` (K, 2) waypoints, or the reason there is none."""

    cells: np.ndarray | None
    plane: np.ndarray | None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.cells is not None


def plan_path(omap: ObstacleMap, start_plane, goal_plane, snap_radius: float = 0.5) -> Plan:
    """A* on the navigable map from ``start_plane`` to ``goal_plane`` (plane, m)."""
    nav = omap.navigable
    f = omap.frame
    k = snap_radius / f.resolution
    s_cell, g_cell = f.to_cell(np.asarray(start_plane, float)), f.to_cell(np.asarray(goal_plane, float))
    s = nearest_cell(nav, s_cell, k)
    if s is None:
        return Plan(None, None, f"start cell {s_cell.tolist()} has no navigable cell within {snap_radius} m")
    g = nearest_cell(nav, g_cell, k)
    if g is None:
        return Plan(None, None, f"goal cell {g_cell.tolist()} has no navigable cell within {snap_radius} m")
    comps = omap.components()
    box = comps.box
    cells = None
    if comps.label(s) and comps.label(s) == comps.label(g):
        # A* inside the labelled window: every navigable cell lies in it, and the search orders
        # cells by row-major index, which a window keeps, so the path is the whole-grid one
        off = np.array([box.r0, box.c0])
        cells = astar(nav[box.slices], np.subtract(s, off), np.subtract(g, off), comps.labels)
        cells = None if cells is None else cells + off
    if cells is None:
        return Plan(None, None, f"no path from cell {list(s)} to cell {list(g)} on the navigable map")
    return Plan(cells, f.to_plane(cells))


@dataclass(frozen=True)
class FollowStep:
    """One follower decision: the action to take (``None`` once finished), the status and why."""

    action: Action | None
    status: str
    reason: str = ""


class PathFollower:
    """Drives the agent to one target with discrete actions (forward step, turn angle of a preset)."""

    def __init__(self, config: FollowerConfig | None = None):
        self.config = config or FollowerConfig()
        self.target: np.ndarray | None = None
        self.plan: Plan | None = None
        self.replans = 0
        self.actions = 0
        self.status = ARRIVED
        self.reason = ""
        self._map_version = -1
        self._frame = None
        self._last_pos: np.ndarray | None = None
        self._last_action: Action | None = None
        self._stuck = 0
        self._progress = 0

    def start(self, omap: ObstacleMap, agent_plane, target_plane) -> FollowStep:
        """Plan to ``target_plane``; the returned step has status ``moving`` or ``unreachable``."""
        self.target = np.asarray(target_plane, dtype=float).reshape(2)
        self.replans = self.actions = self._stuck = self._progress = 0
        self._last_pos = None
        self._last_action = None
        return self._replan(omap, agent_plane, first=True)

    def _replan(self, omap: ObstacleMap, agent_plane, first: bool = False) -> FollowStep:
        self.plan = plan_path(omap, agent_plane, self.target, self.config.snap_radius)
        self._map_version, self._frame = omap.version, omap.frame
        self._progress = 0
        if not first:
            self.replans += 1
        if not self.plan.ok:
            return self._finish(UNREACHABLE, f"target {self.target.round(3).tolist()} unreachable: {self.plan.reason}")
        self.status, self.reason = MOVING, ""
        return FollowStep(None, MOVING)

    def _finish(self, status: str, reason: str) -> FollowStep:
        self.status, self.reason = status, reason
        return FollowStep(None, status, reason)

    def _path_blocked(self, omap: ObstacleMap) -> bool:
        """Whether the remaining path crosses a cell that is no longer navigable."""
        cells = omap.frame.to_cell(self.plan.plane[self._progress:])
        inside = omap.frame.contains(cells)
        if not inside.all():
            return True
        return not bool(omap.navigable[cells[:, 0], cells[:, 1]].all())

    def step(self, omap: ObstacleMap, agent_plane, heading: float) -> FollowStep:
        """The next action for an agent at ``agent_plane`` facing ``heading`` (plane / Habitat radians)."""
        cfg = self.config
        if self.status != MOVING:
            return FollowStep(None, self.status, self.reason)
        p = np.asarray(agent_plane, dtype=float).reshape(2)
        end = self.plan.plane[-1]
        if min(np.hypot(*(self.target - p)), np.hypot(*(end - p))) <= cfg.arrival_radius:
            return self._finish(ARRIVED, "")
        if self._last_action is Action.FORWARD and self._last_pos is not None:
            moved = float(np.hypot(*(p - self._last_pos)))
            self._stuck = self._stuck + 1 if moved < cfg.forward_step / 4 else 0
            if self._stuck >= cfg.stuck_limit:
                return self._finish(STUCK, f"{self._stuck} forward actions moved the agent < {cfg.forward_step / 4:.3f} m")
        if self.actions >= cfg.max_actions:
            return self._finish(BUDGET, f"{cfg.max_actions} actions without reaching the target")
        if omap.version != self._map_version:
            if omap.frame != self._frame or self._path_blocked(omap):
                res = self._replan(omap, p)
                if self.status != MOVING:
                    return res
            self._map_version = omap.version
        aim = self._aim(omap, p)
        err = wrap_angle(np.arctan2(aim[1] - p[1], aim[0] - p[0]) - heading)
        half = np.deg2rad(cfg.turn_angle_deg) / 2.0
        if err > half:
            action = Action.LEFT
        elif err < -half:
            action = Action.RIGHT
        else:
            action = Action.FORWARD
        self.actions += 1
        self._last_action, self._last_pos = action, p
        return FollowStep(action, MOVING)

    def _aim(self, omap: ObstacleMap, p: np.ndarray) -> np.ndarray:
        """The farthest path point within ``lookahead`` that the agent sees along a navigable line.

        Progress along the path is monotone (the nearest path point from the last progress on);
        requiring a clear line keeps the agent from cutting corners into the inflation.
        """
        pts = self.plan.plane
        d = np.hypot(*(pts[self._progress:] - p).T)
        self._progress += int(np.argmin(d))
        rest = pts[self._progress:]
        within = np.nonzero(np.hypot(*(rest - p).T) <= self.config.lookahead)[0]
        last = int(within[-1]) if within.size else 0
        if last == len(rest) - 1:
            return rest[-1]
        nav = omap.navigable
        a = omap.frame.to_cell(p)
        for k in range(last, 0, -1):
            if line_clear(nav, a, omap.frame.to_cell(rest[k])):
                return rest[k]
        return rest[min(1, len(rest) - 1)]

    def goto_waypoints(self, omap: ObstacleMap) -> np.ndarray:
        """(K, 3) Habitat waypoints of the current plan with straight clear segments (for a ``goto`` executor)."""
        if self.plan is None or not self.plan.ok:
            return np.zeros((0, 3))
        wp = simplify_path(omap.navigable, self.plan.cells) if omap.frame == self._frame else self.plan.cells
        pts = self._frame.to_plane(wp)
        c = omap.frame.to_cell(self.target)
        if omap.frame == self._frame and omap.frame.contains(c) and omap.navigable[c[0], c[1]]:
            pts[-1] = self.target
        return plane_to_habitat(pts, omap.habitat_height())
