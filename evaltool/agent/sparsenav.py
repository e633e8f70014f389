"""``sparsenav-<maker>``: SparseNav's loop (the paper's loop) as a closed-loop policy.

:class:`SparseNavConfig` names the components; :class:`SparseNavPolicy` builds them for an episode
(:meth:`~SparseNavPolicy.start_episode`: ground truth reaches only the components whose class says
``privileged = True``, :meth:`~SparseNavPolicy.needs_truth` lists them) into the
:class:`~evaltool.agent.loop.EpisodeLoop`, which holds the step order (query, trigger, segmenter and
M_S, candidates, decision maker, progress; ``evaltool/agent/loop.py``), and drives it with the
simulator (:meth:`~SparseNavPolicy.run_episode`): each action's depth updates the obstacle map M_G;
A* and the :class:`~evaltool.geometry.follower.PathFollower` execute each chosen candidate with
discrete actions, the maker's stop test runs after every action. The open-loop replay drives the same
loop with logged frames (:mod:`evaltool.replay.open_loop`). Every maker sees the goal-free
:class:`~evaltool.agent.task.TaskView`; a privileged one also gets the
:class:`~evaltool.agent.truth.GroundTruth` handle through the decision context.

Choices where the paper is silent (ours, config fields): the map is updated after every action, not
only at decisions; a decision whose candidate yields no action (unreachable, already there) counts as
idle, and after ``max_idle_decisions`` in a row the agent turns ``idle_turns`` times to see more.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from evaltool.agent.decision import DECISION_MAKERS
from evaltool.agent.loop import EpisodeLoop, NoDecisions
from evaltool.agent.policy import POLICIES, EpisodeHooks, EpisodeOutcome, Policy
from evaltool.agent.task import TaskView
from evaltool.agent.truth import GroundTruth
from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.agent.vlm.setup import preflight
from evaltool.agent.vlm.visibility import VLMVisibilityJudge
from evaltool.configs import to_plain
from evaltool.data.actions import Action
from evaltool.errors import ConfigError
from evaltool.geometry.candidates import CANDIDATE_SETS
from evaltool.geometry.config import CandidateConfig, FollowerConfig, MapConfig
from evaltool.geometry.egocentric import BEV_VIEWS
from evaltool.perception.frame_recognition import FrameRecognizer
from evaltool.perception.instructions import INSTRUCTION_MANAGERS
from evaltool.perception.memory import LandmarkMemory, MemoryConfig
from evaltool.perception.segmenters import SEGMENTERS, make_segmenter
from evaltool.perception.step import Grounding
from evaltool.perception.triggers import SCHEDULES, TRIGGERS, make_trigger
from evaltool.perception.visibility import VisibilityConfig, VisibilityModel
from evaltool.registry import check_components, coerce_config, component

SEMANTIC_SCOPES = ("none", "dense", "instruction")
INSTRUCTION_MODES = ("subinstructions", "full")
VISIBILITY_JUDGES = ("stand-in", "vlm")


@dataclass(frozen=True)
class SparseNavConfig:
    """The defaults are the SparseNav default of the ablation tables
    (``evaltool/ablate/tables/bases/sparsenav.yaml``, less its speed choice ``depth_stride: 2``):
    non-privileged ``language-rules`` decisions, instruction-scope grounding on the on-demand
    sub-instruction trigger, E_t of 3 frames. The privileged oracle variant is ``sparsenav-oracle``
    (:class:`SparseNavOracleConfig`).

    Attributes:
    candidate_set: the candidate-set axis, a name of ``CANDIDATE_SETS`` (``frontier``, ``local``,
        ``frontier+front``, ``frontier+front+sides``).
    decision_maker: a name of ``DECISION_MAKERS``.
    decision_maker_config: mapping validated against that maker's config (``None``: its defaults).
    instruction_manager: a name of ``INSTRUCTION_MANAGERS`` (``rules``; ``annotated``: the gold
        decomposition, a privileged stand-in).
    instruction_mode: ``subinstructions`` (the manager's sub-goals with progress) or ``full`` (one
        sub-goal holding the whole instruction and every label).
    progress_tracking: advance q_t when the maker says the active sub-goal is complete (bool); off,
        the maker sees the sub-goals without an active one and the query holds every label.
    frame_memory: E_t, the last k observations given to the maker (count; 0 = none).
    landmark_memory: keep M_S entries after their sub-goal is over (bool); off, only the active
        query's groundings are kept.
    semantic_scope: grounding scope: ``none``, ``dense`` (every category) or ``instruction`` (the
        active query).
    schedule: when to ground: ``continuous`` (every decision), ``periodic`` (the ``periodic``
        trigger) or ``on-demand`` (the ``trigger`` named).
    trigger: the trigger of the ``on-demand`` schedule (``periodic``, ``visibility``, ``subinstruction``).
    trigger_config: mapping for that trigger (e.g. ``period``, ``cooldown``), ``None``: its defaults.
    segmenter: the segmenter (``oracle`` [stand-in], ``box``, ``vlm-coarse``, ``sam3``).
    segmenter_config: mapping for that segmenter, ``None``: its defaults.
    memory: landmark memory M_S settings.
    visibility: settings of the privileged visibility stand-in (the trigger's judgement).
    instruction_manager_config: mapping for a manager with settings (``rules``: ``{lookahead: true|false}``,
        the next landmark-bearing sub-goal's labels in the query or the paper's Q_i alone; ``llm``:
        ``{client: {...}}``); ``None``: its defaults (managers without settings take none).
    visibility_judge: who judges visibility for the triggers: ``stand-in`` (the privileged seeded
        model) or ``vlm`` (the chat model of ``visibility_judge_config``, from the RGB frame; trigger
        precision/recall are still scored against the simulator's truth).
    visibility_judge_config: for ``vlm``: a :class:`~evaltool.agent.vlm.config.VLMClientConfig` mapping.
    map: M_G settings; ``None``: ``MapConfig`` defaults with the preset's agent height (z_max),
        agent radius (inflation) and depth range.
    depth_stride: the pixel stride of those preset-derived map settings (``"auto"``: about two
        samples per cell at the far end of the range, ``MapConfig.stride_for``; an integer >= 1
        otherwise); with ``map`` given, its own ``depth_stride`` applies and this must stay ``"auto"``.
    candidates: candidate generation settings.
    follower: path-follower settings; ``None``: defaults. Its forward step and turn angle are always
        the preset's.
    bev_view: BEV representation for the decision maker, a name of ``BEV_VIEWS``.
    bev_size: BEV image (width, height) in pixels.
    initial_turns: LEFT turns at the start to look around before the first decision (count; 0 = none).
    max_idle_decisions: decisions in a row that produce no action before the agent turns (count).
    idle_turns: LEFT turns made then (count).
    """

    candidate_set: str = component(CANDIDATE_SETS, "frontier+front+sides")
    decision_maker: str = component(DECISION_MAKERS, "language-rules")
    decision_maker_config: Any = None
    instruction_manager: str = component(INSTRUCTION_MANAGERS, "rules")
    instruction_mode: str = "subinstructions"
    progress_tracking: bool = True
    frame_memory: int = 3
    landmark_memory: bool = True
    semantic_scope: str = "instruction"
    schedule: str = "on-demand"
    trigger: str = component(TRIGGERS, "subinstruction")
    trigger_config: Any = None
    segmenter: str = component(SEGMENTERS, "oracle")
    segmenter_config: Any = None
    memory: MemoryConfig = field(default_factory=MemoryConfig)
    visibility: VisibilityConfig = field(default_factory=VisibilityConfig)
    instruction_manager_config: Any = None
    visibility_judge: str = "stand-in"
    visibility_judge_config: Any = None
    map: MapConfig | None = None
    depth_stride: int | str = "auto"
    candidates: CandidateConfig = field(default_factory=CandidateConfig)
    follower: FollowerConfig | None = None
    bev_view: str = component(BEV_VIEWS, "agent_heading_up")
    bev_size: tuple[int, int] = (512, 512)
    initial_turns: int = 0
    max_idle_decisions: int = 2
    idle_turns: int = 6

    def __post_init__(self):
        check_components(self)
        for name, value, allowed in (("semantic_scope", self.semantic_scope, SEMANTIC_SCOPES),
                                     ("schedule", self.schedule, SCHEDULES),
                                     ("instruction_mode", self.instruction_mode, INSTRUCTION_MODES)):
            if value not in allowed:
                raise ConfigError(f"{name} = {value!r}: expected one of {', '.join(allowed)}")
        if self.visibility_judge not in VISIBILITY_JUDGES:
            raise ConfigError(f"visibility_judge = {self.visibility_judge!r}: expected one of {', '.join(VISIBILITY_JUDGES)}")
        if self.visibility_judge == "vlm" and self.visibility_judge_config is None:
            raise ConfigError("visibility_judge = 'vlm' needs visibility_judge_config (the chat model's client settings)")
        if self.frame_memory < 0:
            raise ConfigError(f"frame_memory = {self.frame_memory!r}: expected a count >= 0")
        MapConfig(depth_stride=self.depth_stride)  # the same check as the map's own field
        if self.map is not None and self.depth_stride != "auto":
            raise ConfigError(f"depth_stride = {self.depth_stride!r} with a map: set map.depth_stride instead")
        for name in ("initial_turns", "max_idle_decisions", "idle_turns"):
            if getattr(self, name) < (0 if name == "initial_turns" else 1):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected a count >= {0 if name == 'initial_turns' else 1}")


@POLICIES.register("sparsenav")
class SparseNavPolicy(Policy):
    """The geometric loop with the decision maker its config names."""

    name = "sparsenav"
    Config = SparseNavConfig

    def __init__(self, config: SparseNavConfig | None = None):
        super().__init__(config)
        cfg = self.config
        self.maker_config = DECISION_MAKERS.spec(cfg.decision_maker, cfg.decision_maker_config,
                                                 where="policy_config.decision_maker_config").config
        self.segmenter_config = SEGMENTERS.spec(cfg.segmenter, cfg.segmenter_config, where="policy_config.segmenter_config").config
        self.make_trigger()  # validates trigger_config now
        self.manager_config = INSTRUCTION_MANAGERS.spec(cfg.instruction_manager, cfg.instruction_manager_config,
                                                        where="policy_config.instruction_manager_config").config
        self.judge_config = None
        if cfg.visibility_judge == "vlm":
            self.judge_config = coerce_config(VLMClientConfig, cfg.visibility_judge_config,
                                              where="policy_config.visibility_judge_config")
            try:  # the key and the cache folder, now, before any request is billed
                preflight(self.judge_config, sends=True)
            except ConfigError as exc:
                raise ConfigError(f"policy_config.visibility_judge_config.{exc.message}") from None

    @property
    def stand_ins(self) -> tuple[str, ...]:
        cfg = self.config
        out = [*DECISION_MAKERS.get(cfg.decision_maker).stand_ins, *INSTRUCTION_MANAGERS.get(cfg.instruction_manager).stand_ins]
        if cfg.decision_maker == "vlm":  # the decisions its fallback makes are not the model's
            fb = self.maker_config.fallback
            out.append(f"vlm dry run: no request is sent; every decision is the fallback {fb!r}'s" if self.maker_config.dry_run
                       else f"vlm fallback: {fb!r} decides where the reply stays invalid after one repair (rows: vlm_fallbacks)")
        if self.reads_sightings:
            out += FrameRecognizer.stand_ins_of(DECISION_MAKERS.get(cfg.decision_maker).recognition(self.maker_config))
        if cfg.semantic_scope == "none":
            out.append("semantics: none (no trigger, segmentation or landmark memory)")
            return tuple(out)
        out += make_segmenter(cfg.segmenter, self.segmenter_config).stand_ins
        if self.make_trigger().needs_visibility and cfg.visibility_judge == "stand-in":
            out += VisibilityModel(cfg.visibility).stand_ins
        return tuple(out)

    def make_trigger(self):
        """The schedule's trigger (:func:`evaltool.perception.triggers.make_trigger`)."""
        cfg = self.config
        return make_trigger(cfg.schedule, cfg.trigger, cfg.trigger_config)

    def needs_truth(self, *, decisions: bool = True, segmenter=None) -> dict[str, list[str]]:
        """The components that need the ground truth, by what of it they read: ``scene`` (a privileged
        decision maker: the scene's objects and goal distance; none without ``decisions``),
        ``instructions`` (a privileged instruction manager: the gold sub-instructions) and ``instances``
        (a privileged segmenter, the visibility stand-in of a trigger that judges visibility unless the
        chat model judges it, ``visibility_judge: vlm``: the instance images). ``segmenter``: the episode's, where it is built already."""
        cfg = self.config
        out: dict[str, list[str]] = {"scene": [], "instructions": [], "instances": []}
        if decisions and DECISION_MAKERS.get(cfg.decision_maker).privileged:
            out["scene"].append(cfg.decision_maker)
        if INSTRUCTION_MANAGERS.get(cfg.instruction_manager).privileged:
            out["instructions"].append(cfg.instruction_manager)
        if cfg.semantic_scope != "none":
            seg = segmenter if segmenter is not None else make_segmenter(cfg.segmenter, self.segmenter_config)
            out["instances"] += [n for n, need in ((cfg.segmenter, seg.privileged),
                                                   ("visibility stand-in", self.make_trigger().needs_visibility
                                                    and cfg.visibility_judge == "stand-in")) if need]
        return out

    @property
    def reads_sightings(self) -> bool:
        """Whether the decision maker reads the frame-recognition stand-in's sightings of E_t."""
        recognition = DECISION_MAKERS.get(self.config.decision_maker).recognition(self.maker_config)
        return recognition is not None and recognition.enabled and self.config.frame_memory > 0

    @property
    def needs_rgb(self) -> bool:
        """The sam3 segmenter reads RGB (directly or under box / vlm-coarse); so does a decision maker
        that sends the last-k frames (``needs_rgb`` of its class, with ``frame_memory`` > 0)."""
        cfg = self.config
        if DECISION_MAKERS.get(cfg.decision_maker).needs_rgb and cfg.frame_memory > 0:
            return True
        if cfg.visibility_judge == "vlm" and cfg.semantic_scope != "none":
            return True
        if cfg.semantic_scope == "none":
            return False
        base = getattr(self.segmenter_config, "base", None)
        return cfg.segmenter == "sam3" or base == "sam3"

    def describe(self) -> dict:
        d = super().describe()
        d["config"]["decision_maker_config"] = to_plain(self.maker_config)
        d["config"]["segmenter_config"] = to_plain(self.segmenter_config)
        d["config"]["instruction_manager_config"] = to_plain(self.manager_config)
        return {**d, "decision_maker": self.config.decision_maker, "candidate_set": self.config.candidate_set,
                "semantic_scope": self.config.semantic_scope, "instruction_manager": self.config.instruction_manager}

    def unread_config(self) -> dict[str, str]:
        cfg = self.config
        maker = DECISION_MAKERS.get(cfg.decision_maker)
        out = {}
        if not maker.reads_bev:
            why = f"the {cfg.decision_maker} decision maker reads no BEV image"
            out.update(bev_view=why, bev_size=why)
        # E_t reaches only the maker (the loop pushes frames; nothing else reads them): as RGB, or as
        # the frame-recognition stand-in's sightings
        if not maker.needs_rgb and maker.recognition(self.maker_config) is None:
            out["frame_memory"] = f"the {cfg.decision_maker} decision maker reads no frames of E_t"
        return out

    #: the settings that reach the maker only as images (the BEV render, the RGB frames of E_t)
    IMAGE_FIELDS = frozenset({"bev_view", "bev_size", "frame_memory"})

    def unmeasured_text(self, fields) -> str:
        if set(fields) <= self.IMAGE_FIELDS:
            return f"not measurable with decision maker {self.config.decision_maker} (reads no image)"
        return super().unmeasured_text(fields)

    def frame_stride(self, preset) -> int:
        """The map's depth stride for the preset's camera, unless something reads whole frames between
        decisions (RGB for a maker or segmenter): the frame memory E_t then needs full frames."""
        if self.needs_rgb:
            return 1
        return self.map_config(preset).stride_for(preset.depth_intrinsics)

    def frame_ceiling(self, preset) -> tuple[float, float] | None:
        """The obstacle map ignores points at or above ``z_max`` over the floor and depths below its
        ``min_depth``; nothing else reads a frame between decisions unless whole frames are needed."""
        if self.needs_rgb:
            return None
        m = self.map_config(preset)
        return (m.z_max, m.min_depth)

    def map_config(self, preset) -> MapConfig:
        if self.config.map is not None:
            return self.config.map
        return MapConfig(z_max=preset.agent_height, agent_radius=preset.agent_radius,
                         min_depth=max(0.05, preset.min_depth), max_depth=preset.max_depth,
                         depth_stride=self.config.depth_stride)

    def start_episode(self, env, truth: GroundTruth | None, *, decisions: bool = True) -> EpisodeLoop:
        """Build the episode's components: ground truth reaches only the privileged ones. Without
        ``decisions`` (an open-loop replay that only perceives) the maker is :class:`NoDecisions`."""
        cfg = self.config
        truth = truth if truth is not None else GroundTruth.from_env(env)
        segmenter = make_segmenter(cfg.segmenter, self.segmenter_config) if cfg.semantic_scope != "none" else None
        needing = [n for names in self.needs_truth(decisions=decisions, segmenter=segmenter).values() for n in names]
        if needing and truth is None:
            raise ConfigError(f"privileged component(s) {', '.join(needing)} need the simulator's ground truth, "
                              "which this environment does not have")
        maker = DECISION_MAKERS.get(cfg.decision_maker)(self.maker_config) if decisions else NoDecisions()
        man_cls = INSTRUCTION_MANAGERS.get(cfg.instruction_manager)
        manager = man_cls() if self.manager_config is None else man_cls(self.manager_config)
        text = env.episode.instruction.text
        goals = manager.decompose(text, truth if manager.privileged else None)
        if cfg.instruction_mode == "full":
            goals = manager.full(text, goals)
        task = TaskView.of(env.episode, goals, cfg.instruction_mode)
        maker.reset(task)
        grounding = None if segmenter is None else self.make_grounding(env, truth, segmenter)
        return EpisodeLoop(cfg, env, self.map_config(env.preset), maker, manager, task, truth, grounding)

    def make_grounding(self, env, truth: GroundTruth | None, segmenter) -> Grounding:
        """Steps 3-4 for one episode with ``segmenter``; truth only to privileged parts."""
        cfg = self.config
        episode_id = str(env.episode.episode_id)
        segmenter.reset(episode_id, truth if segmenter.privileged else None)
        visibility = judge = None
        if truth is not None:  # the privileged stand-in: the record's truth (and the judge without vlm)
            visibility = VisibilityModel(cfg.visibility)
            visibility.reset(episode_id, truth)
        if self.judge_config is not None:  # the chat model judges, from the frame without instance image
            judge = VLMVisibilityJudge(self.judge_config)
        preset = env.preset
        return Grounding(self.make_trigger(), segmenter, LandmarkMemory(cfg.memory), visibility, truth,
                         (max(0.05, preset.min_depth), preset.max_depth), keep_memory=cfg.landmark_memory, judge=judge)

    def run_episode(self, env, hooks: EpisodeHooks, truth: GroundTruth | None = None) -> EpisodeOutcome:
        """One episode driven by the simulator: each decision's choice is executed with A* and the
        follower (stopping where the maker's stop test says so); ``truth`` is the runner's ground-truth
        handle (built from ``env`` when omitted)."""
        ep = self.start_episode(env, truth)
        ep.observe(env.reset())
        ep.turn(self.config.initial_turns)
        idle = 0
        while not env.done:
            s = ep.decide(hooks)
            if s.decision.stop:
                env.act(Action.STOP)
                return EpisodeOutcome("stop", ep.index, ep.outcome_stats())
            taken, reason = ep.execute(s.chosen) if s.chosen is not None else (0, None)
            if reason:
                hooks.on_decision(ep.index, candidates=[], candidate_id=None, rationale=reason, stop=True,
                                  decision_maker=ep.maker.name)
                env.act(Action.STOP)
                return EpisodeOutcome("stop", ep.index + 1, ep.outcome_stats())
            idle = idle + 1 if taken == 0 else 0
            if idle >= self.config.max_idle_decisions:
                ep.stats["idle-turns"] += 1
                ep.turn(self.config.idle_turns)
                idle = 0
        return EpisodeOutcome("step-limit", ep.index, ep.outcome_stats())


@dataclass(frozen=True)
class SparseNavOracleConfig(SparseNavConfig):
    """``sparsenav-oracle``'s defaults: the privileged oracle decision maker and no semantics (the
    geometry's upper bound with a perfect chooser); every other field as :class:`SparseNavConfig`."""

    decision_maker: str = component(DECISION_MAKERS, "oracle")
    semantic_scope: str = "none"
    frame_memory: int = 1


class SparseNavOraclePolicy(SparseNavPolicy):
    """``sparsenav-oracle``: the loop with the privileged oracle decision maker."""

    name = "sparsenav-oracle"
    Config = SparseNavOracleConfig

    def __init__(self, config: SparseNavConfig | None = None):
        cfg = config or SparseNavOracleConfig()
        if cfg.decision_maker != "oracle":
            raise ConfigError(f"policy sparsenav-oracle runs the oracle decision maker, not {cfg.decision_maker!r}; "
                              "use policy sparsenav to pick another")
        super().__init__(cfg)


POLICIES.add("sparsenav-oracle", SparseNavOraclePolicy)
