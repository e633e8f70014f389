"""Episodes of one generated scene: sample routes, follow them, describe them, keep the grounded
ones; every dropped candidate's reason is counted.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evaltool.data.episode import Episode, Goal, Instruction, LandmarkAnnotation, SubInstruction
from evaltool.data.pose import heading_to_quaternion
from evaltool.datasets.follower import FollowedRoute, follow_route
from evaltool.datasets.instructions import InstructionConfig, RouteDescriber, join_instruction
from evaltool.datasets.manifest import SplitSpec
from evaltool.datasets.routes import Rejection, Route, RouteConfig, approach_points, sample_route
from evaltool.scenes.scene import Scene
from evaltool.sim.geodesic import shortest_path
from evaltool.sim.navigable import NavigableMap
from evaltool.sim.render import Renderer


@dataclass
class SceneEpisodes:
    """What one scene contributed: episodes, their gt entries, rejection counts."""

    episodes: list[Episode] = field(default_factory=list)
    gt: dict[str, dict[str, Any]] = field(default_factory=dict)
    rejections: Counter = field(default_factory=Counter)
    candidates: int = 0


def reference_path(navmap: NavigableMap, start: np.ndarray, waypoints) -> np.ndarray:
    """Start, the string-pulled corners of the geodesic path through each waypoint, the goal."""
    # geometry.astar imports cv2, and `evaltool datasets list` (which imports this module) runs on the
    # base install: cv2 is an optional extra ([sim])
    from evaltool.geometry.astar import simplify_path

    points = [start]
    prev = start
    for w in waypoints:
        path = shortest_path(navmap, prev, w)
        cells = navmap.cells_of(path[1:-1])
        if len(cells) > 2:
            cells = simplify_path(navmap.grid, cells)
        points.extend(navmap.cell_centers(cells)[1:-1] if len(cells) > 2 else [])
        points.append(w)
        prev = w
    return np.round(np.stack(points), 6)


@dataclass(frozen=True)
class Candidate:
    """A candidate that passed every check: its route, the gt follower's path, its sub-instructions."""

    route: Route
    followed: FollowedRoute
    subs: list[SubInstruction]


def sample_candidate(scene: Scene, navmap: NavigableMap, approach: dict, renderer, spec: SplitSpec, *, style: str,
                     preset, rng: np.random.Generator, route_cfg: RouteConfig,
                     instruction_cfg: InstructionConfig) -> Candidate | Rejection:
    """One candidate episode: a route sampled, followed by the gt driver and described, or why it failed."""
    via_count = int(rng.integers(spec.via_landmarks[0], spec.via_landmarks[1] + 1))
    route = sample_route(
        scene, navmap, approach, rng, geodesic_range=spec.geodesic_range, via_count=via_count,
        turn_angle=preset.turn_angle, cfg=route_cfg,
    )
    if isinstance(route, Rejection):
        return route
    followed = follow_route(scene, navmap, route, preset, renderer=renderer)
    if isinstance(followed, Rejection):
        return followed
    describer = RouteDescriber(scene, style, rng, instruction_cfg, spec.wording)
    subs = describer.describe(followed.locations, followed.headings, route.goal_object, route.via, spec.sub_instructions)
    if isinstance(subs, Rejection):
        return subs
    return Candidate(route, followed, subs)


def make_episode(scene: Scene, navmap: NavigableMap, cand: Candidate, eid: int, *, style: str, split: str) -> Episode:
    """The VLN-CE episode ``eid`` of a kept candidate (RxR style adds the instruction's RxR fields)."""
    route, subs = cand.route, cand.subs
    ids = sorted({int(i) for s in subs for i in s.landmark_ids})
    landmarks = tuple(
        LandmarkAnnotation(str(i), scene.objects[i].category, np.round(scene.objects[i].center, 6), np.round(scene.objects[i].extents, 6))
        for i in ids
    )
    rxr = style == "rxr"
    instruction = Instruction(
        text=join_instruction(subs),
        tokens=(),
        instruction_id=str(eid) if rxr else None,
        language="en-US" if rxr else None,
        annotator_id="evaltool-generator" if rxr else None,
        edit_distance=0.0 if rxr else None,
    )
    return Episode(
        episode_id=str(eid),
        scene_id=scene.scene_id,
        start_position=np.round(route.start, 6),
        start_rotation=tuple(round(v, 9) for v in heading_to_quaternion(route.heading)),
        goals=(Goal(np.round(route.goal, 6), 3.0),),
        instruction=instruction,
        reference_path=reference_path(navmap, route.start, route.waypoints),
        sub_instructions=tuple(subs),
        split=split,
        landmarks=landmarks,
        trajectory_id=str(eid),
        info={"geodesic_distance": round(route.geodesic, 6), "route_length": round(route.length, 6),
              "goal_object_id": str(route.goal_object)},
    )


def gt_entry(followed: FollowedRoute) -> dict[str, Any]:
    """The gt file's entry of a followed route: its locations, actions and FORWARD count."""
    return {"locations": followed.locations, "actions": followed.actions, "forward_steps": int(len(followed.locations) - 1)}


def scene_episodes(
    scene: Scene,
    navmap: NavigableMap,
    spec: SplitSpec,
    *,
    style: str,
    preset,
    rng: np.random.Generator,
    first_id: int,
    split: str,
    route_cfg: RouteConfig | None = None,
    instruction_cfg: InstructionConfig | None = None,
) -> SceneEpisodes:
    """Up to ``spec.episodes_per_scene`` episodes of one scene, ids from ``first_id``: candidates are
    drawn until enough are kept or ``max_attempts_per_episode`` per wanted episode were tried."""
    route_cfg = route_cfg or RouteConfig()
    instruction_cfg = instruction_cfg or InstructionConfig()
    out = SceneEpisodes()
    approach = approach_points(scene, navmap, route_cfg)
    renderer = Renderer(scene)
    budget = spec.episodes_per_scene * spec.max_attempts_per_episode
    while len(out.episodes) < spec.episodes_per_scene and out.candidates < budget:
        out.candidates += 1
        cand = sample_candidate(scene, navmap, approach, renderer, spec, style=style, preset=preset, rng=rng,
                                route_cfg=route_cfg, instruction_cfg=instruction_cfg)
        if isinstance(cand, Rejection):
            out.rejections[cand.reason] += 1
            continue
        eid = first_id + len(out.episodes)
        out.episodes.append(make_episode(scene, navmap, cand, eid, style=style, split=split))
        out.gt[str(eid)] = gt_entry(cand.followed)
    short = spec.episodes_per_scene - len(out.episodes)
    if short:
        out.rejections["scene ran out of attempts"] += short
    return out
