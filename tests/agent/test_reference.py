"""The reference policy: the shortest geodesic path with goto, STOP on arrival; SR = 1 by geodesic distance."""

from __future__ import annotations

import ast
import types
from pathlib import Path

import numpy as np
import pytest

import evaltool.agent.reference as ref
from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.agent.reference import segment_clear, simplify_waypoints
from evaltool.agent.truth import GroundTruth
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError
from evaltool.scenes.resolve import open_scene
from evaltool.scoring import ScoreOptions, score
from evaltool.sim.env import SimEnv
from evaltool.sim.geodesic import shortest_path
from tests.runs.bench import load_tiny


def test_reference_reaches_every_goal(tiny_bench):
    _, root, build = tiny_bench
    episodes = load_tiny(build)
    policy = make_policy("reference")
    trajs = {}
    for ep in episodes:
        env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r")
        out = policy.run_episode(env, EpisodeHooks())
        assert out.reason == "stop"
        trajs[ep.episode_id] = env.trajectory()
        assert trajs[ep.episode_id].stop_called
        assert trajs[ep.episode_id].distance_to_goal[-1] < 0.3  # within goto's tolerance plus the goal's cell leg
    result = score(episodes, trajs, ScoreOptions(distance=f"geodesic:{root}", n_boot=0))
    assert result.metrics["sr"] == 1.0
    assert result.metrics["spl"] > 0.85  # walked / geodesic close to 1 (turns do not add length)
    assert any("not an agent" in s for s in policy.stand_ins)


def test_simplified_waypoints_are_straight_navigable_legs(tiny_bench):
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r")
    path = shortest_path(env.navmap, ep.start_position, ep.goal_positions[0])
    wps = simplify_waypoints(env.navmap, path)
    assert len(wps) <= len(path) - 1
    np.testing.assert_allclose(wps[-1], path[-1])
    legs = habitat_to_plane(np.vstack([path[:1], wps]))
    assert all(segment_clear(env.navmap, a, b, 0.02) for a, b in zip(legs[:-1], legs[1:], strict=True))


def test_reference_reads_its_path_and_distances_through_the_truth_handle(tiny_bench):
    """Privileged like the oracle: the path, the navigable checks and the start distance come from the
    ground-truth handle it is given (here one whose goal lies elsewhere), not from the simulator."""
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r")
    real = GroundTruth.from_env(env)
    asked = []

    def goal_path(start):
        asked.append("path")
        return real.goal_path(start)

    def navigable(points):
        asked.append("navigable")
        return real.is_navigable_plane(points)

    handle = GroundTruth({}, (), lambda p: np.full(len(np.reshape(p, (-1, 3))), 42.0), ep.episode_id,
                         goal_path=goal_path, navigable=navigable)
    out = make_policy("reference").run_episode(env, EpisodeHooks(), truth=handle)
    assert out.reason == "stop" and out.stats["start_distance"] == 42.0  # the handle's distance, not the env's
    assert asked[0] == "path" and "navigable" in asked
    bare = types.SimpleNamespace(episode=ep)
    with pytest.raises(ConfigError, match="policy reference needs the simulator's ground truth"):
        make_policy("reference").run_episode(bare, EpisodeHooks())


def test_the_agent_package_does_not_import_the_simulator_for_the_reference():
    tree = ast.parse(Path(ref.__file__).read_text())
    names = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not {m for m in names if m and m.startswith("evaltool.sim")}
