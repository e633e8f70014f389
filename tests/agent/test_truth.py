"""Privilege as a handle: the ground truth (goal, instance image) a non-privileged component can never reach."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest

import evaltool.agent.sparsenav as sparsenav
from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionMaker
from evaltool.agent.policy import EpisodeHooks, make_policy
from evaltool.agent.task import TaskView
from evaltool.agent.truth import GroundTruth, LoggedFrames
from evaltool.agent.vlm.visibility import VLMVisibilityJudge
from evaltool.data.actions import Action
from evaltool.data.episode import Episode
from evaltool.data.observation import Observation, TruthFrame
from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.memory import LandmarkMemory
from evaltool.perception.segmenters import SEGMENTERS, make_segmenter
from evaltool.scenes.generator.catalogue import CATALOGUE
from evaltool.scenes.resolve import open_scene
from evaltool.sim.env import SimEnv
from tests.agent.vlm.server import ScriptedServer, completion
from tests.runs.bench import load_tiny

#: what no non-privileged component may reach (types by name: the simulator, the episode, the truth)
TRUTH_KINDS = {"SimEnv", "Episode", "GroundTruth", "NavigableMap", "Scene", "Goal", "SubInstruction", "TruthFrame",
               "VisibilityModel", "LoggedFrames"}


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


def assert_blind(root, goal) -> None:
    """Nothing reachable from ``root`` is the simulator, the episode, the truth handle or a frame with an
    instance image, and no array holds the goal position (or the reference path, which ends there)."""
    objs = _reachable(root)
    kinds = {type(o).__name__ for o in objs}
    assert not kinds & TRUTH_KINDS, kinds & TRUTH_KINDS
    assert not any(hasattr(o, "instance_ids") for o in objs if not isinstance(o, types.MethodType))
    arrays = [a for o in objs for a in getattr(o, "__dict__", {}).values() if isinstance(a, np.ndarray)]
    arrays += [getattr(o, f) for o in objs if hasattr(o, "__dataclass_fields__") for f in o.__dataclass_fields__
               if isinstance(getattr(o, f), np.ndarray)]
    for a in arrays:
        if a.ndim and a.shape[-1] == 3 and a.dtype.kind == "f":
            assert not np.any(np.all(np.isclose(a.reshape(-1, 3), goal, atol=1e-6), axis=1))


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
    for ctx in _Spy.seen:
        assert ctx.truth is None
        assert_blind(ctx, ep.goal_positions[0])
        assert all(type(f) is Observation for f in ctx.state.frames)  # the simulator's instance image is truth too
    assert len(_Spy.seen[-1].state.frames) == 2


class _TinySam:
    """A stand-in for SAM 3's model: every prompt, one instance (the image's central quarter), score 0.9."""

    def __call__(self, images, prompts):
        import torch

        b, _, s, _ = images.shape
        logits = torch.full((b, 1, s // 4, s // 4), -10.0)
        logits[:, :, s // 16: 3 * s // 16, s // 16: 3 * s // 16] = 10.0
        return logits, torch.full((b, 1), 0.9)


class _Seen:
    """What the loop handed each spied component: (component, privileged, frame) per call."""

    def __init__(self):
        self.calls: list[tuple[str, bool, object]] = []
        self.components: list = []

    def spy_segmenter(self, seg, name: str) -> None:
        for part in (seg, getattr(seg, "base", None)):
            if part is None:
                continue
            if type(part).__name__ == "Sam3Segmenter":
                part._model = _TinySam()
            real = part.segment

            def segment(obs, labels, _real=real, _part=part):
                self.calls.append((f"segmenter {type(_part).__name__}", _part.privileged, obs))
                return _real(obs, labels)

            part.segment = segment
            if hasattr(part, "segment_frames"):  # the privileged oracle asks the handle for its frames itself
                real_frames = part.segment_frames

                def segment_frames(frames, labels, _real=real_frames, _part=part):
                    self.calls.append((f"segmenter {type(_part).__name__}", _part.privileged, None))
                    return _real(frames, labels)

                part.segment_frames = segment_frames
            self.components.append(part)

    def named(self, prefix: str) -> list:
        return [c for c in self.calls if c[0].startswith(prefix)]


#: every semantic scope with grounding x every registered segmenter x every visibility judge
SCOPED = [(scope, seg, judge) for scope in sparsenav.SEMANTIC_SCOPES if scope != "none"
          for seg in sorted(SEGMENTERS.names()) for judge in sparsenav.VISIBILITY_JUDGES]


@pytest.mark.parametrize("scope, segmenter, judge", [("none", "oracle", "stand-in"), *SCOPED])
def test_no_non_privileged_component_sees_an_instance_image_or_the_goal(tiny_bench, tmp_path, monkeypatch,
                                                                        scope, segmenter, judge):
    """Every semantic scope, every registered segmenter, every visibility judge: the decision maker,
    the segmenters (privileged ones included: their frames come without instance image, the image
    only through the handle), the VLM judge and the landmark memory are handed frames without an
    instance image, and the non-privileged ones hold nothing of the truth."""
    if segmenter == "sam3":
        pytest.importorskip("torch")
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    goal = ep.goal_positions[0]
    seen = _Seen()
    real_make = sparsenav.make_segmenter

    def make(name, config=None, **kw):
        seg = real_make(name, config, **kw)
        seen.spy_segmenter(seg, name)
        return seg

    monkeypatch.setattr(sparsenav, "make_segmenter", make)
    real_ground, real_judge = LandmarkMemory.ground, VLMVisibilityJudge.judge

    def ground(mem, label, mask, obs, *a):
        seen.calls.append(("memory", False, obs))
        seen.components.append(mem)
        return real_ground(mem, label, mask, obs, *a)

    def vlm_judge(j, obs, labels):
        seen.calls.append(("judge", False, obs))
        seen.components.append(j)
        return real_judge(j, obs, labels)

    monkeypatch.setattr(LandmarkMemory, "ground", ground)
    monkeypatch.setattr(VLMVisibilityJudge, "judge", vlm_judge)
    cfg = {"decision_maker": "test-spy", "frame_memory": 2, "semantic_scope": scope, "segmenter": segmenter,
           "schedule": "on-demand", "trigger": "visibility", "visibility_judge": judge,
           **({"segmenter_config": {"image_size": 64}} if segmenter == "sam3" else {})}
    everything = completion(json.dumps({"labels": sorted(CATALOGUE), "visible": True, "ground": True}))
    with ScriptedServer(default=(200, everything)) as srv:
        if judge == "vlm":
            cfg["visibility_judge_config"] = {"base_url": srv.base_url, "model": "m", "api_key_env": "",
                                              "cache_mode": "off", "max_retries": 0}
        _Spy.seen.clear()
        env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", max_steps=30)
        make_policy("sparsenav", cfg).run_episode(env, EpisodeHooks(), truth=GroundTruth.from_env(env))
    assert _Spy.seen
    for ctx in _Spy.seen:
        assert ctx.truth is None
        assert_blind(ctx, goal)
    frames = {}
    for who, privileged, frame in seen.calls:
        if frame is None and privileged:  # segment_frames: the oracle's frames come from its handle
            continue
        assert type(frame) is Observation, who  # no instance image, whoever it is
        frames[id(frame)] = frame
    for frame in frames.values():
        assert_blind(frame, goal)
    for comp in {id(c): c for c in seen.components}.values():
        if not getattr(comp, "privileged", False):  # the memory, the VLM judge, sam3
            assert getattr(comp, "truth", None) is None
            assert_blind(comp, goal)
    if scope != "none" and judge == "vlm":  # the model sees every label: the trigger fires, all parts run
        assert seen.named("judge") and seen.named("segmenter") and srv.requests
        if SEGMENTERS.get(segmenter).localization != "coarse":
            assert seen.named("memory")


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
    assert not hasattr(obs, "instance_ids")  # the observation has none: the handle serves it
    frame = truth.frame()
    assert isinstance(frame, TruthFrame) and frame.depth is obs.depth
    image = truth.instance_image(step=0)
    assert image is frame.instance_ids and image.shape == obs.depth.shape
    with pytest.raises(PerceptionError, match="current frame is of step 0, not 3"):
        truth.instance_image(step=3)
    path = truth.goal_path(ep.start_position)
    assert np.allclose(path[0], ep.start_position) and np.allclose(path[-1], ep.goal_positions[0])
    assert truth.is_navigable_plane(np.array([[-ep.start_position[2], -ep.start_position[0]]])).tolist() == [True]
    visible = truth.visible_objects(image)
    ids, counts = np.unique(image[image >= 0], return_counts=True)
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
    # at a pose the loop has left, the handle renders what the camera saw there (frame recognition)
    assert truth.renders_instances and np.array_equal(truth.instances_at(frame, 1), image)
    assert np.array_equal(truth.instances_at(frame, 4), image[::4, ::4])
    env.step(Action.LEFT)
    assert np.array_equal(truth.instances_at(frame, 2), image[::2, ::2])
    bare = GroundTruth({}, (), None, "e9")
    assert not bare.renders_instances
    for ask, what in ((bare.frame, "no frames"), (lambda: bare.goal_path(ep.start_position), "no geodesic paths"),
                      (lambda: bare.is_navigable_plane(np.zeros((1, 2))), "no navigable map"),
                      (lambda: bare.instances_at(frame, 4), "renders no instance images")):
        with pytest.raises(PerceptionError, match=what):
            ask()


def test_a_replay_feeds_the_handle_its_logged_frames():
    """``LoggedFrames``: the loop gets each logged frame without its instance image, the handle serves
    that frame's (none before the first frame, ``None`` ids where the log has none)."""
    from evaltool.data.observation import CameraIntrinsics

    intr = CameraIntrinsics.from_hfov(90, 4, 4)
    frames = LoggedFrames()
    truth = GroundTruth({}, (), None, "e1")
    truth.set_frames(frames)
    with pytest.raises(PerceptionError, match="no logged frame has been replayed yet"):
        truth.frame()
    ids = np.arange(16, dtype=np.int32).reshape(4, 4)
    shown = frames.feed(TruthFrame(np.ones((4, 4), np.float32), intr, np.eye(4), extras={"step_index": 4}, instance_ids=ids))
    assert type(shown) is Observation and truth.instance_image(step=4) is ids
    plain = frames.feed(Observation(np.ones((4, 4), np.float32), intr, np.eye(4)))
    assert type(plain) is Observation and truth.frame().instance_ids is None
    with pytest.raises(PerceptionError, match="this frame has no instance image"):
        truth.instance_image()


def test_the_vlm_judge_needs_no_truth_the_stand_in_does(tiny_bench):
    """The visibility stand-in is privileged (it reads the instance image); the VLM judge is not, so a
    trigger judged by it runs where there is no ground truth."""
    _, root, build = tiny_bench
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r")
    bare = types.SimpleNamespace(episode=ep, preset=env.preset)
    cfg = {"semantic_scope": "instruction", "schedule": "on-demand", "trigger": "visibility", "segmenter": "sam3"}
    assert make_policy("sparsenav", cfg).needs_truth()["instances"] == ["visibility stand-in"]
    pytest.importorskip("torch")
    judge = {"base_url": "http://127.0.0.1:9/v1", "model": "m", "api_key_env": "", "cache_mode": "off"}
    policy = make_policy("sparsenav", {**cfg, "visibility_judge": "vlm", "visibility_judge_config": judge})
    assert policy.needs_truth() == {"scene": [], "instructions": [], "instances": []}
    g = policy.make_grounding(bare, None, make_segmenter("sam3", policy.segmenter_config))
    assert isinstance(g.judge, VLMVisibilityJudge) and g.visibility is None and g.truth is None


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
