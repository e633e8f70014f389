"""``sparsenav-<maker>``: SparseNav's geometric loop (the paper's loop, steps 1, 5 and 6).

Each action's depth updates the obstacle map M_G (step 1). At each decision the configured candidate
set C_t is built (step 5) and the decision maker named in the config picks one (or stops); A* and
the :class:`~evaltool.geometry.follower.PathFollower` execute it with discrete actions and the
candidate is marked visited (step 6). The instruction manager named in the config decomposes the
instruction into sub-goals and tracks progress q_t (step 2); the agent state M_t lives in one
:class:`~evaltool.agent.state.AgentState`. The loop does not know which maker it runs: every maker
sees the goal-free :class:`~evaltool.agent.task.TaskView`; a privileged one (``privileged = True``)
also gets the :class:`~evaltool.agent.truth.GroundTruth` handle through the decision context, every
other component gets ``None`` there. With a semantic scope other than ``none`` each decision runs,
in the paper's order, the query (step 2), the schedule's trigger (step 3) and, when it fires, the
segmenter and the landmark memory M_S (step 4, :class:`~evaltool.perception.step.Grounding`) before
the candidates and the maker (steps 5-6); landmarks appear on the BEV with their labels.

Choices where the paper is silent (ours, config fields): the map is updated after every action, not
only at decisions; a decision whose candidate yields no action (unreachable, already there) counts as
idle, and after ``max_idle_decisions`` in a row the agent turns ``idle_turns`` times to see more.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

from evaltool.agent.configs import build_dataclass
from evaltool.agent.decision import DECISION_MAKERS, DecisionContext, DecisionMaker
from evaltool.agent.policy import POLICIES, EpisodeHooks, EpisodeOutcome, Policy
from evaltool.agent.state import AgentState, FrameBuffer
from evaltool.agent.task import TaskView
from evaltool.agent.truth import GroundTruth
from evaltool.data.actions import Action
from evaltool.errors import ConfigError, GeometryError
from evaltool.geometry.config import CandidateConfig, FollowerConfig, MapConfig
from evaltool.perception.frame_recognition import FrameRecognizer, frame_recognizer
from evaltool.perception.instructions import INSTRUCTION_MANAGERS, InstructionManager
from evaltool.perception.memory import LandmarkMemory, MemoryConfig
from evaltool.perception.segmenters import SEGMENTERS, make_segmenter
from evaltool.perception.triggers import TRIGGERS, AlwaysTrigger
from evaltool.perception.visibility import VisibilityConfig, VisibilityModel
from evaltool.scenes.generator.catalogue import CATALOGUE

#: the dense scope's labels: every category of the generator's catalogue (a fixed vocabulary, like a
#: detector's class list; not the scene's contents)
DENSE_VOCABULARY: tuple[str, ...] = tuple(CATALOGUE)

SEMANTIC_SCOPES = ("none", "dense", "instruction")
SCHEDULES = ("continuous", "periodic", "on-demand")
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

    candidate_set: str = "frontier+front+sides"
    decision_maker: str = "language-rules"
    decision_maker_config: Any = None
    instruction_manager: str = "rules"
    instruction_mode: str = "subinstructions"
    progress_tracking: bool = True
    frame_memory: int = 3
    landmark_memory: bool = True
    semantic_scope: str = "instruction"
    schedule: str = "on-demand"
    trigger: str = "subinstruction"
    trigger_config: Any = None
    segmenter: str = "oracle"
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
    bev_view: str = "agent_heading_up"
    bev_size: tuple[int, int] = (512, 512)
    initial_turns: int = 0
    max_idle_decisions: int = 2
    idle_turns: int = 6

    def __post_init__(self):
        from evaltool.geometry.candidates import CANDIDATE_SETS
        from evaltool.geometry.egocentric import BEV_VIEWS

        CANDIDATE_SETS.get(self.candidate_set)
        DECISION_MAKERS.get(self.decision_maker)
        BEV_VIEWS.get(self.bev_view)
        INSTRUCTION_MANAGERS.get(self.instruction_manager)
        for name, value, allowed in (("semantic_scope", self.semantic_scope, SEMANTIC_SCOPES),
                                     ("schedule", self.schedule, SCHEDULES),
                                     ("instruction_mode", self.instruction_mode, INSTRUCTION_MODES)):
            if value not in allowed:
                raise ConfigError(f"{name} = {value!r}: expected one of {', '.join(allowed)}")
        TRIGGERS.get(self.trigger)
        SEGMENTERS.get(self.segmenter)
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


class NoDecisions:
    """The maker slot of an episode started without decisions: never consulted, sees no truth."""

    name = "none"
    privileged = False

    def reset(self, task) -> None:
        """Nothing to reset."""


def candidate_dicts(candidates) -> list[dict[str, Any]]:
    """JSON-ready candidates for the log: id, kind, position (3, m), visited, projected."""
    return [{"id": int(c.id), "kind": c.kind.value, "position": [float(v) for v in c.position],
             "visited": bool(c.visited), "projected": bool(c.projected)} for c in candidates]


class EpisodeLoop:
    """The state of one episode of the loop (M_t, ids, follower, components) and its actions
    (:meth:`SparseNavPolicy.start_episode` builds it; the open-loop replay drives it over a log).

    ``env`` is the simulator (trusted infrastructure, never handed to a component); ``truth`` reaches
    only the components whose class says ``privileged = True``.
    """

    def __init__(self, policy: SparseNavPolicy, env, maker: DecisionMaker, manager: InstructionManager,
                 task: TaskView, truth: GroundTruth | None, grounding=None):
        from evaltool.geometry.candidates import CandidateIds
        from evaltool.geometry.follower import PathFollower
        from evaltool.geometry.obstacle_map import ObstacleMap

        cfg, preset = policy.config, env.preset
        self.cfg, self.env, self.maker, self.manager, self.task = cfg, env, maker, manager, task
        self.grounding = grounding
        memory = grounding.memory if grounding is not None else None
        self.state = AgentState(ObstacleMap(policy.map_config(preset)), memory, FrameBuffer(cfg.frame_memory),
                                manager.start(task.sub_goals))
        self.last_obs = None
        self.omap = self.state.omap
        self.ids = CandidateIds(cfg.candidates.id_match_radius)
        base = cfg.follower or FollowerConfig()
        self.follower = PathFollower(replace(base, forward_step=preset.forward_step, turn_angle_deg=preset.turn_angle_deg))
        self.maker_truth = truth if maker.privileged else None
        self.recognizer = frame_recognizer(maker, env, truth)  # privileged; its sightings reach the maker
        self.stats: Counter = Counter()

    def observe(self, obs) -> None:
        self.state.observe(obs)
        self.last_obs = obs

    def whole_frame(self):
        """The last observation as a whole frame (a sparse frame of ``SimEnv(frame_stride=k)`` is
        rendered in full for its pose): what perception reads at a decision."""
        obs = self.last_obs
        if obs is not None and obs.extras.get("sparse"):
            obs = self.last_obs = self.env.full_observation()
        return obs

    def decision_frame(self, object_ids=None, pad: int = 0):
        """What perception reads at a decision: the whole frame (:meth:`whole_frame`), or, given
        ``object_ids`` (privileged: the ground-truth handle's, for a reader of those objects' pixels
        and ``pad`` pixels around them only), the simulator's frame cast only there
        (``SimEnv.observation_of``) where the last observation is a sparse frame: the same pixels
        there, fewer rays."""
        obs = self.last_obs
        if object_ids is not None and obs is not None and obs.extras.get("sparse") and hasattr(self.env, "observation_of"):
            return self.env.observation_of(object_ids, pad)
        return self.whole_frame()

    def act(self, action: Action) -> None:
        self.observe(self.env.step(action))

    def turn(self, n: int) -> None:
        for _ in range(n):
            if self.env.done:
                return
            self.act(Action.LEFT)

    def query(self) -> tuple[str, ...]:
        """Step 2: the active landmark query (every label without progress tracking); at a transition
        (every active label reliably localized) the next sub-goal's labels join it, unless the manager
        gives the paper's query alone (``joins_at_transition`` off: ``rules`` with ``lookahead: false``)."""
        goals, progress = self.task.sub_goals, self.state.progress
        if not self.cfg.progress_tracking:
            return tuple(dict.fromkeys(lab for g in goals for lab in g.landmarks))
        q = self.manager.query(goals, progress)
        mem = self.state.memory
        if q and self.manager.joins_at_transition and mem is not None and all(mem.reliable(lab) for lab in q):
            q = self.manager.query(goals, progress, lookahead=True)
        return q

    def active_labels(self) -> tuple[str, ...]:
        """The active sub-instruction's landmark labels without any look-ahead (every label without
        progress tracking): what the record judges trigger relevance against."""
        goals = self.task.sub_goals
        if not self.cfg.progress_tracking:
            return tuple(dict.fromkeys(lab for g in goals for lab in g.landmarks))
        return self.manager.active_labels(goals, self.state.progress)

    def perceive(self, index: int, instruction: tuple[str, ...], hooks: EpisodeHooks) -> None:
        """Steps 3-4: the trigger and, when it fires, segmentation into M_S; the record goes to the hooks.
        ``instruction``: the step-2 query (:meth:`query`, look-ahead labels included)."""
        g = self.grounding
        if g is None:
            return
        query = DENSE_VOCABULARY if self.cfg.semantic_scope == "dense" else instruction
        active = self.active_labels()
        # on-demand reads the view for something new of the instruction's query, whatever the scope asks
        # the segmenter for (docs/perception.md, "Dense scope and the on-demand schedule")
        watched = instruction if self.cfg.schedule == "on-demand" else query
        rec = g.step(index, self.env.num_actions, self.decision_frame, query, active, instruction, watched)
        entries = [e.as_dict() for e in g.memory.snapshot()] if rec.updated else None
        hooks.on_perception(index, rec.as_dict(), trigger=g.trigger.name, segmenter=g.segmenter.name, landmarks=entries)

    def apply(self, decision) -> None:
        """Execution feedback on q_t: the maker's completion flag advances progress (never in ``full``
        mode: its one sub-goal is the whole instruction, over only at the stop)."""
        if self.cfg.instruction_mode == "full":
            return
        if self.cfg.progress_tracking and decision.subinstruction_complete:
            self.state.progress = self.state.progress.advance()

    def context(self, index: int, candidates: list) -> DecisionContext:
        from evaltool.geometry.render import RenderConfig, render_bev

        p, th, omap, cfg = self.env.plane_position, self.env.heading, self.omap, self.cfg
        bev_cfg = RenderConfig(view=cfg.bev_view, size=cfg.bev_size)
        view = self.state.view()
        if not cfg.progress_tracking:
            view = replace(view, progress=None)
        from evaltool.geometry.render import MapLabel

        labels = tuple(MapLabel(e.label, e.centre) for e in view.landmarks)
        return DecisionContext(
            task=self.task, index=index, step=self.env.num_actions, agent_plane=p, heading=th,
            candidates=candidates, omap=omap, bev=lambda: render_bev(omap, p, th, candidates, labels, bev_cfg).image,
            state=view, truth=self.maker_truth,
            sightings=() if self.recognizer is None else self.recognizer.sightings(view.frames, th, self.task),
        )

    def outcome_stats(self) -> dict:
        """The per-episode row's stats: the loop's counters and, with grounding, its ``perception`` block."""
        out: dict = dict(self.stats)
        if self.grounding is not None:
            out["perception"] = self.grounding.summary()
        out.update(self.maker.episode_stats())  # the maker's own counters (vlm_* requests, tokens, cost)
        return out

    def candidates(self) -> list:
        from evaltool.geometry.candidates import generate_candidates

        try:
            return generate_candidates(self.omap, self.env.plane_position, self.env.heading, self.cfg.candidates,
                                       self.cfg.candidate_set, self.ids)
        except GeometryError:
            self.stats["agent-off-map"] += 1  # no navigable cell of M_G near the agent
            return []

    def execute(self, candidate, index: int) -> tuple[int, str | None]:
        """Follow A* to ``candidate``; (actions taken, stop reason if the maker asked to stop)."""
        env, omap = self.env, self.omap
        omap.mark_visited(candidate.plane)
        self.follower.start(omap, env.plane_position, candidate.plane)
        taken = 0
        while not env.done:
            st = self.follower.step(omap, env.plane_position, env.heading)
            if st.action is None:
                self.stats[f"follower-{st.status}"] += 1
                return taken, None
            self.act(st.action)
            taken += 1
            if env.done:
                break
            reason = self.maker.check_stop(self.context(index, []))
            if reason:
                return taken, reason
        return taken, None


@POLICIES.register("sparsenav")
class SparseNavPolicy(Policy):
    """The geometric loop with the decision maker its config names."""

    name = "sparsenav"
    Config = SparseNavConfig

    def __init__(self, config: SparseNavConfig | None = None):
        super().__init__(config)
        maker_cls = DECISION_MAKERS.get(self.config.decision_maker)
        raw = self.config.decision_maker_config
        self.maker_config = raw if isinstance(raw, maker_cls.Config) else build_dataclass(
            maker_cls.Config, raw, where="policy_config.decision_maker_config")
        seg_cls = SEGMENTERS.get(self.config.segmenter)
        raw = self.config.segmenter_config
        self.segmenter_config = raw if isinstance(raw, seg_cls.Config) else build_dataclass(
            seg_cls.Config, raw, where="policy_config.segmenter_config")
        self.make_trigger()  # validates trigger_config now
        man_cls = INSTRUCTION_MANAGERS.get(self.config.instruction_manager)
        raw = self.config.instruction_manager_config
        man_config_cls = getattr(man_cls, "Config", None)
        if man_config_cls is None and raw is not None:
            raise ConfigError(f"instruction manager {self.config.instruction_manager!r} takes no settings "
                              "(policy_config.instruction_manager_config)")
        self.manager_config = None if man_config_cls is None else (raw if isinstance(raw, man_config_cls) else build_dataclass(
            man_config_cls, raw, where="policy_config.instruction_manager_config"))
        self.judge_config = None
        if self.config.visibility_judge == "vlm":
            from evaltool.agent.vlm.config import VLMClientConfig

            raw = self.config.visibility_judge_config
            self.judge_config = raw if isinstance(raw, VLMClientConfig) else build_dataclass(
                VLMClientConfig, raw, where="policy_config.visibility_judge_config")
            from evaltool.agent.vlm.setup import preflight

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
        recognition = DECISION_MAKERS.get(cfg.decision_maker).recognition(self.maker_config)
        if recognition is not None and cfg.frame_memory > 0:
            out += FrameRecognizer.stand_ins_of(recognition)
        if cfg.semantic_scope == "none":
            out.append("semantics: none (no trigger, segmentation or landmark memory)")
            return tuple(out)
        out += make_segmenter(cfg.segmenter, self.segmenter_config).stand_ins
        if self.make_trigger().needs_visibility and cfg.visibility_judge == "stand-in":
            out += VisibilityModel(cfg.visibility).stand_ins
        return tuple(out)

    def make_trigger(self):
        """The schedule's trigger: every decision, the ``periodic`` trigger, or the named one."""
        cfg = self.config
        if cfg.schedule == "continuous":
            return AlwaysTrigger()
        cls = TRIGGERS.get("periodic" if cfg.schedule == "periodic" else cfg.trigger)
        raw = cfg.trigger_config
        return cls(raw if isinstance(raw, cls.Config) else build_dataclass(cls.Config, raw, where="policy_config.trigger_config"))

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
        from evaltool.agent.configs import to_plain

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
        maker = DECISION_MAKERS.get(cfg.decision_maker)(self.maker_config) if decisions else NoDecisions()
        man_cls = INSTRUCTION_MANAGERS.get(cfg.instruction_manager)
        manager = man_cls() if self.manager_config is None else man_cls(self.manager_config)
        truth = truth if truth is not None else GroundTruth.from_env(env)
        needing = [n for n, c in ((cfg.decision_maker, maker), (cfg.instruction_manager, manager)) if c.privileged]
        if needing and truth is None:
            raise ConfigError(f"privileged component(s) {', '.join(needing)} need the simulator's ground truth, "
                              "which this environment does not have")
        text = env.episode.instruction.text
        goals = manager.decompose(text, truth if manager.privileged else None)
        if cfg.instruction_mode == "full":
            goals = manager.full(text, goals)
        task = TaskView.of(env.episode, goals, cfg.instruction_mode)
        maker.reset(task)
        return EpisodeLoop(self, env, maker, manager, task, truth, self.make_grounding(env, truth))

    def make_grounding(self, env, truth: GroundTruth | None):
        """Steps 3-4 for one episode (``None`` with scope ``none``); truth only to privileged parts."""
        from evaltool.perception.step import Grounding

        cfg = self.config
        if cfg.semantic_scope == "none":
            return None
        trigger = self.make_trigger()
        segmenter = make_segmenter(cfg.segmenter, self.segmenter_config)
        needing = [n for n, need in ((cfg.segmenter, segmenter.privileged), ("visibility stand-in", trigger.needs_visibility))
                   if need]
        if needing and truth is None:
            raise ConfigError(f"privileged component(s) {', '.join(needing)} need the simulator's ground truth, "
                              "which this environment does not have")
        episode_id = str(env.episode.episode_id)
        segmenter.reset(episode_id, truth if segmenter.privileged else None)
        visibility = None
        if truth is not None:
            visibility = VisibilityModel(cfg.visibility)
            visibility.reset(episode_id, truth)
        if self.judge_config is not None:  # the chat model judges; the stand-in keeps the truth for P/R
            from evaltool.agent.vlm.visibility import VLMVisibilityJudge

            visibility = VLMVisibilityJudge(self.judge_config, truth=visibility)
        preset = env.preset
        return Grounding(trigger, segmenter, LandmarkMemory(cfg.memory), visibility, truth,
                         (max(0.05, preset.min_depth), preset.max_depth), keep_memory=cfg.landmark_memory)

    def run_episode(self, env, hooks: EpisodeHooks, truth: GroundTruth | None = None) -> EpisodeOutcome:
        """One episode; ``truth`` is the runner's ground-truth handle (built from ``env`` when omitted)."""
        ep = self.start_episode(env, truth)
        maker = ep.maker
        ep.observe(env.reset())
        ep.turn(self.config.initial_turns)
        index, idle = 0, 0
        while not env.done:
            ep.state.query = ep.query()
            hooks.on_progress(index, ep.state.progress.active, ep.state.progress.completed_flags(), ep.state.query)
            ep.perceive(index, ep.state.query, hooks)
            cands = ep.candidates()
            ctx = ep.context(index, cands)
            d = maker.decide(ctx)
            chosen = next((c for c in cands if c.id == d.candidate_id), None)
            hooks.on_decision(index, candidates=candidate_dicts(cands), candidate_id=d.candidate_id, rationale=d.rationale,
                              target=None if chosen is None else chosen.position, stop=d.stop,
                              decision_maker=maker.name, bev=ctx.bev, subinstruction_complete=d.subinstruction_complete,
                              cache_key=d.cache_key)
            index += 1
            ep.apply(d)
            if d.stop:
                env.act(Action.STOP)
                return EpisodeOutcome("stop", index, ep.outcome_stats())
            taken, reason = ep.execute(chosen, index) if chosen is not None else (0, None)
            if reason:
                hooks.on_decision(index, candidates=[], candidate_id=None, rationale=reason, stop=True,
                                  decision_maker=maker.name)
                env.act(Action.STOP)
                return EpisodeOutcome("stop", index + 1, ep.outcome_stats())
            idle = idle + 1 if taken == 0 else 0
            if idle >= self.config.max_idle_decisions:
                ep.stats["idle-turns"] += 1
                ep.turn(self.config.idle_turns)
                idle = 0
        return EpisodeOutcome("step-limit", index, ep.outcome_stats())


@dataclass(frozen=True)
class SparseNavOracleConfig(SparseNavConfig):
    """``sparsenav-oracle``'s defaults: the privileged oracle decision maker and no semantics (the
    geometry's upper bound with a perfect chooser); every other field as :class:`SparseNavConfig`."""

    decision_maker: str = "oracle"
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
