"""Privilege as a handle: the ground truth a non-privileged maker's context can never reach."""

from __future__ import annotations

import types

import numpy as np
import pytest

from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionMaker
from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.agent.task import TaskView
from evaltool.agent.truth import GroundTruth
from evaltool.data.episode import Episode
from evaltool.errors import ConfigError, PerceptionError
from evaltool.scenes.resolve import open_scene
from evaltool.sim.env import SimEnv
from tests.runs.bench import load_tiny


class _Spy(DecisionMaker):
    """A non-privileged maker that keeps every context it is given and walks on the first candidate."""

    name = "test-spy"
    privileged = False
    seen: list = []
    tasks: list = []

    def reset(self, task):
        _Spy.tasks.append(task)

    def decide(self, ctx):
        _Spy.seen.append(ctx)
        if ctx.index >= 3:
            return Decision(None, stop=True, rationale="enough")
        return Decision(ctx.candidates[0].id if ctx.candidates else None, rationale="first")


class _SeeingSpy(_Spy):
    """The spy with the frame-recognition stand-in's sightings in its contexts (as language-rules has)."""

    name = "test-seeing-spy"

    @classmethod
    def recognition(cls, config):
        from evaltool.perception.frame_recognition import FrameRecognitionConfig

        return FrameRecognitionConfig(miss_rate=0.0)


if "test-spy" not in DECISION_MAKERS:
    DECISION_MAKERS.add("test-spy", _Spy)
    DECISION_MAKERS.add("test-seeing-spy", _SeeingSpy)


def _reachable(root, limit=200_000):
    """Every object reachable from ``root`` through attributes, containers and closures."""
    seen, stack, out = set(), [root], []
    while stack and len(seen) < limit:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (str, bytes, int, float, bool, type(None), type, types.ModuleType)):
            continue
        seen.add(id(obj))
        out.append(obj)
        if isinstance(obj, dict):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif isinstance(obj, types.FunctionType):
            stack.extend(c.cell_contents for c in (obj.__closure__ or ()))
            stack.extend(obj.__defaults__ or ())
        elif isinstance(obj, types.MethodType):
            stack.append(obj.__self__)
        elif isinstance(obj, np.ndarray):
            continue
        else:
            stack.extend(getattr(obj, "__dict__", {}).values())
            for slot in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, slot):
                    stack.append(getattr(obj, slot))
            if hasattr(obj, "__dataclass_fields__"):
                stack.extend(getattr(obj, f) for f in obj.__dataclass_fields__)
    return out


@pytest.mark.parametrize("maker", ["test-spy", "test-seeing-spy"])
def test_a_non_privileged_makers_context_holds_no_goal(tiny_bench, maker):
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    _Spy.seen.clear()
    _Spy.tasks.clear()
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", max_steps=80)
    make_policy("sparsenav", {"decision_maker": maker, "frame_memory": 2}).run_episode(env, EpisodeHooks())
    if maker == "test-seeing-spy":  # the sightings are plain data: they pass the same walk below
        assert all(type(s).__name__ == "Sighting" for ctx in _Spy.seen for s in ctx.sightings)
        assert any(ctx.sightings for ctx in _Spy.seen), "no landmark seen in the episode: the walk proves little"
    else:
        assert all(ctx.sightings == () for ctx in _Spy.seen)
    assert len(_Spy.seen) >= 2 and _Spy.tasks[0].instruction == ep.instruction.text
    goal = ep.goal_positions[0]
    for ctx in _Spy.seen:
        assert ctx.truth is None
        objs = _reachable(ctx)
        kinds = {type(o).__name__ for o in objs}
        assert not kinds & {"SimEnv", "Episode", "GroundTruth", "NavigableMap", "Scene", "Goal", "SubInstruction"}, kinds
        arrays = [a for o in objs for a in getattr(o, "__dict__", {}).values() if isinstance(a, np.ndarray)]
        arrays += [getattr(o, f) for o in objs if hasattr(o, "__dataclass_fields__") for f in o.__dataclass_fields__
                   if isinstance(getattr(o, f), np.ndarray)]
        for a in arrays:  # no array holds the goal position or the reference path
            if a.ndim and a.shape[-1] == 3 and a.dtype.kind == "f":
                assert not np.any(np.all(np.isclose(a.reshape(-1, 3), goal, atol=1e-6), axis=1))
        for frame in ctx.state.frames:
            assert frame.instance_ids is None  # the simulator's instance image is truth too
    assert len(_Spy.seen[-1].state.frames) == 2


def test_task_view_copies_no_goal_field():
    fields = set(TaskView.__dataclass_fields__)
    assert fields == {"episode_id", "scene_id", "instruction", "language", "sub_goals", "mode"}
    assert not fields & {"goals", "gt_locations", "reference_path", "landmarks", "sub_instructions", "info"}
    assert {"goals", "gt_locations", "reference_path", "landmarks"} <= set(Episode.__dataclass_fields__)


def test_ground_truth_from_a_simulator_episode(tiny_bench):
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    scene = open_scene(ep.scene_id, root)
    env = SimEnv(scene, ep, "r2r")
    obs = env.reset()
    truth = GroundTruth.from_env(env)
    d = truth.goal_distance(np.stack([ep.start_position, ep.goal_positions[0]]))
    assert d[0] == pytest.approx(float(env.distance_to_goal(ep.start_position)[0])) and d[1] < 0.1
    visible = truth.visible_objects(obs.instance_ids)
    ids, counts = np.unique(obs.instance_ids[obs.instance_ids >= 0], return_counts=True)
    assert visible == dict(zip(ids.tolist(), counts.tolist(), strict=True))
    oid = next(iter(scene.objects))
    assert truth.category(oid) == scene.objects[oid].category
    assert np.allclose(truth.centre(oid), scene.objects[oid].center)
    cat = scene.objects[oid].category
    same = sorted(i for i, o in scene.objects.items() if o.category == cat)
    assert truth.objects_of(cat).tolist() == same and truth.objects_of("no such category").tolist() == []
    other = next(o.category for o in scene.objects.values() if o.category != cat)
    assert truth.objects_in([other, "no such category", cat]).tolist() == truth.objects_of(other).tolist() + same
    assert truth.objects_in([]).tolist() == []
    gold = ep.sub_instructions[-1]
    assert truth.landmark_ids(len(ep.sub_instructions) - 1) == tuple(int(x) for x in gold.landmark_ids)
    assert truth.landmark_ids(99) == ()
    with pytest.raises(PerceptionError, match="object id 99999 is not in the scene"):
        truth.category(99999)
    with pytest.raises(PerceptionError, match=r"object ids \[99999\]"):
        truth.centres([oid, 99999])
    with pytest.raises(PerceptionError, match="no instance image"):
        truth.visible_objects(None)
    assert GroundTruth.from_env(types.SimpleNamespace(episode=ep)) is None  # a log replay has no truth


def test_a_privileged_component_without_truth_is_one_clear_error(tiny_bench):
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r")
    bare = types.SimpleNamespace(episode=ep, preset=env.preset)
    with pytest.raises(ConfigError, match="privileged component.*oracle.*ground truth"):
        make_policy("sparsenav", {"decision_maker": "oracle"}).start_episode(bare, None)


def test_an_empty_instruction_is_one_clear_error_before_the_episode_runs(tiny_bench):
    from dataclasses import replace

    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    blank = replace(ep, instruction=replace(ep.instruction, text="  \n "))
    env = SimEnv(open_scene(ep.scene_id, root), blank, "r2r")
    with pytest.raises(PerceptionError, match="instruction text is empty"):
        make_policy("sparsenav").start_episode(env, None)
