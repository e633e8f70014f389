"""The SparseNav episode loop: the step order of one episode, in one place, for both of its drivers.

:class:`EpisodeLoop` holds one episode's agent state M_t, candidate ids, path follower and components
(built by :meth:`~evaltool.agent.sparsenav.SparseNavPolicy.start_episode`) and runs the paper's steps:

1. :meth:`EpisodeLoop.observe` -- every frame updates M_G and enters E_t (after every action).
2. :meth:`EpisodeLoop.decide` -- at a decision: the landmark query (step 2), the schedule's trigger and,
   when it fires, the segmenter and M_S (steps 3-4, its record to ``hooks.on_perception``), the
   candidate set C_t (step 5), the decision maker's choice (step 6, to ``hooks.on_decision``) and the
   choice's progress feedback on q_t; it returns a :class:`LoopStep`.
3. :meth:`EpisodeLoop.check_stop` -- between decisions, the maker's execution-feedback stop test after
   every action.

Two drivers: the simulator (:meth:`~evaltool.agent.sparsenav.SparseNavPolicy.run_episode`: it executes
the choice with A* and the follower, :meth:`EpisodeLoop.execute`) and the logged frames of an episode log
(:func:`evaltool.replay.open_loop.replay_episode`: the logged agent's path, the logged choice marked
visited). ``env`` is the simulator or the logged agent (trusted infrastructure, never handed to a
component); ground truth reaches only the components whose class says ``privileged = True``.
"""

from __future__ import annotations

from collections import Counter
from contextlib import nullcontext
from dataclasses import dataclass, replace
from typing import Any

import evaltool.geometry.candidates as candidate_sets
from evaltool.agent.decision import Decision, DecisionContext, DecisionMaker
from evaltool.agent.policy import EpisodeHooks
from evaltool.agent.state import AgentState, FrameBuffer
from evaltool.agent.task import TaskView
from evaltool.agent.truth import GroundTruth
from evaltool.data.actions import Action
from evaltool.errors import GeometryError
from evaltool.geometry.candidates import CandidateIds
from evaltool.geometry.config import FollowerConfig, MapConfig
from evaltool.geometry.follower import PathFollower
from evaltool.geometry.obstacle_map import ObstacleMap
from evaltool.geometry.render import MapLabel, RenderConfig, render_bev
from evaltool.perception.frame_recognition import frame_recognizer
from evaltool.perception.instructions import InstructionManager
from evaltool.scenes.generator.catalogue import CATALOGUE

#: the dense scope's labels: every category of the generator's catalogue (a fixed vocabulary, like a
#: detector's class list; not the scene's contents)
DENSE_VOCABULARY: tuple[str, ...] = tuple(CATALOGUE)


class NoDecisions:
    """The maker slot of an episode started without decisions: never consulted, sees no truth."""

    name = "none"
    privileged = False

    def reset(self, task) -> None:
        """Nothing to reset."""

    def episode_stats(self) -> dict:
        """No counters."""
        return {}


class _NoMeter:
    """The closed loop's meter: measures nothing (the replay passes its ``CostMeter``)."""

    @staticmethod
    def measure(name: str, pixels: int = 0):
        return nullcontext()


def candidate_dicts(candidates) -> list[dict[str, Any]]:
    """JSON-ready candidates for the log: id, kind, position (3, m), visited, projected."""
    return [{"id": int(c.id), "kind": c.kind.value, "position": [float(v) for v in c.position],
             "visited": bool(c.visited), "projected": bool(c.projected)} for c in candidates]


@dataclass(frozen=True)
class LoopStep:
    """One decision of the loop.

    Attributes:
        index: the decision index.
        query: the step-2 landmark query.
        record: the perception record (``DecisionRecord.as_dict``), ``None`` with semantic scope ``none``.
        candidates: C_t.
        decision: the maker's decision (``None`` in an episode without decisions).
        chosen: the chosen candidate (``None``: a stop, no choice, or no decisions).
    """

    index: int
    query: tuple[str, ...]
    record: dict | None
    candidates: list
    decision: Decision | None = None
    chosen: Any = None


class EpisodeLoop:
    """One episode of the loop (module docstring); ``decides`` is false for an episode started without
    decisions (:class:`NoDecisions`: perception and geometry only)."""

    def __init__(self, cfg, env, map_config: MapConfig, maker: DecisionMaker | NoDecisions,
                 manager: InstructionManager, task: TaskView, truth: GroundTruth | None, grounding=None):
        preset = env.preset
        self.cfg, self.env, self.maker, self.manager, self.task = cfg, env, maker, manager, task
        self.grounding = grounding
        memory = grounding.memory if grounding is not None else None
        self.state = AgentState(ObstacleMap(map_config), memory, FrameBuffer(cfg.frame_memory),
                                manager.start(task.sub_goals))
        self.last_obs = None
        self.omap = self.state.omap
        self.ids = CandidateIds(cfg.candidates.id_match_radius)
        base = cfg.follower or FollowerConfig()
        self.follower = PathFollower(replace(base, forward_step=preset.forward_step, turn_angle_deg=preset.turn_angle_deg))
        self.maker_truth = truth if maker.privileged else None
        self.recognizer = frame_recognizer(maker, truth)  # privileged; only its sightings reach the maker
        self.decides = not isinstance(maker, NoDecisions)
        self.index = 0
        self.stats: Counter = Counter()

    # -- step 1 and the frames perception reads ------------------------------------------------------
    def observe(self, obs) -> None:
        """Step 1: ``obs`` updates M_G and enters E_t."""
        self.state.observe(obs)
        self.last_obs = obs

    def whole_frame(self):
        """The last observation as a whole frame (a sparse frame of ``SimEnv(frames=SparseFrames(k))`` is
        rendered in full for its pose): what perception reads at a decision, without instance image
        (the privileged parts read that frame's through the handle, ``truth.frame``)."""
        obs = self.last_obs
        if obs is not None and obs.extras.get("sparse"):
            obs = self.last_obs = self.env.full_observation()
        return obs

    # -- a decision (steps 2-6) ----------------------------------------------------------------------
    def decide(self, hooks: EpisodeHooks, *, index: int | None = None, meter=None) -> LoopStep:
        """Steps 2-6 at decision ``index`` (``None``: the next one) on the frames observed so far; the
        record and the decision go to ``hooks``; ``meter`` (a replay's ``CostMeter``) times the parts."""
        index = self.index if index is None else index
        meter = meter or _NoMeter
        self.state.query = query = self.query()
        hooks.on_progress(index, self.state.progress.active, self.state.progress.completed_flags(), query)
        record = None
        if self.grounding is not None:
            with meter.measure("perception.step"):
                record = self.perceive(index, query, hooks)
        with meter.measure("geometry.candidates"):
            cands = self.candidates()
        self.index = index + 1
        if not self.decides:
            return LoopStep(index, query, record, cands)
        ctx = self.context(index, cands)
        with meter.measure("decision_maker.decide"):
            d = self.maker.decide(ctx)
        chosen = next((c for c in cands if c.id == d.candidate_id), None)
        hooks.on_decision(index, candidates=candidate_dicts(cands), candidate_id=d.candidate_id, rationale=d.rationale,
                          target=None if chosen is None else chosen.position, stop=d.stop,
                          decision_maker=self.maker.name, bev=ctx.bev, subinstruction_complete=d.subinstruction_complete,
                          cache_key=d.cache_key)
        self.apply(d)
        return LoopStep(index, query, record, cands, d, chosen)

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

    def perceive(self, index: int, instruction: tuple[str, ...], hooks: EpisodeHooks) -> dict | None:
        """Steps 3-4: the trigger and, when it fires, segmentation into M_S; the record (returned) goes to
        the hooks. ``instruction``: the step-2 query (:meth:`query`, look-ahead labels included)."""
        g = self.grounding
        if g is None:
            return None
        query = DENSE_VOCABULARY if self.cfg.semantic_scope == "dense" else instruction
        active = self.active_labels()
        # on-demand reads the view for something new of the instruction's query, whatever the scope asks
        # the segmenter for (docs/perception.md, "Dense scope and the on-demand schedule")
        watched = instruction if self.cfg.schedule == "on-demand" else query
        rec = g.step(index, self.env.num_actions, self.whole_frame, query, active, instruction, watched).as_dict()
        entries = [e.as_dict() for e in g.memory.snapshot()] if rec["updated"] else None
        hooks.on_perception(index, rec, trigger=g.trigger.name, segmenter=g.segmenter.name, landmarks=entries)
        return rec

    def candidates(self) -> list:
        """Step 5: C_t on M_G at the agent's pose (none where the agent is off the map)."""
        try:
            # through the module: benchmarks/bench_loop.py times it by wrapping the module's function
            return candidate_sets.generate_candidates(self.omap, self.env.plane_position, self.env.heading, self.cfg.candidates,
                                       self.cfg.candidate_set, self.ids)
        except GeometryError:
            self.stats["agent-off-map"] += 1  # no navigable cell of M_G near the agent
            return []

    def context(self, index: int, candidates: list) -> DecisionContext:
        """What the maker sees at decision ``index``: the task, the pose, C_t, a view of M_t, the BEV."""
        p, th, omap, cfg = self.env.plane_position, self.env.heading, self.omap, self.cfg
        bev_cfg = RenderConfig(view=cfg.bev_view, size=cfg.bev_size)
        view = self.state.view()
        if not cfg.progress_tracking:
            view = replace(view, progress=None)
        labels = tuple(MapLabel(e.label, e.centre) for e in view.landmarks)
        return DecisionContext(
            task=self.task, index=index, step=self.env.num_actions, agent_plane=p, heading=th,
            candidates=candidates, omap=omap, bev=lambda: render_bev(omap, p, th, candidates, labels, bev_cfg).image,
            state=view, truth=self.maker_truth,
            sightings=() if self.recognizer is None else self.recognizer.sightings(view.frames, th, self.task),
        )

    def apply(self, decision) -> None:
        """Execution feedback on q_t: the maker's completion flag advances progress (never in ``full``
        mode: its one sub-goal is the whole instruction, over only at the stop)."""
        if self.cfg.instruction_mode == "full":
            return
        if self.cfg.progress_tracking and decision.subinstruction_complete:
            self.state.progress = self.state.progress.advance()

    def check_stop(self, index: int | None = None) -> str | None:
        """The maker's execution-feedback stop test after an action, before decision ``index`` (``None``:
        the next one)."""
        return self.maker.check_stop(self.context(self.index if index is None else index, []))

    # -- the simulator driver's actions --------------------------------------------------------------
    def act(self, action: Action) -> None:
        self.observe(self.env.step(action))

    def turn(self, n: int) -> None:
        for _ in range(n):
            if self.env.done:
                return
            self.act(Action.LEFT)

    def execute(self, candidate) -> tuple[int, str | None]:
        """Follow A* to ``candidate``, marked visited; (actions taken, stop reason if the maker asked to stop)."""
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
            reason = self.check_stop()
            if reason:
                return taken, reason
        return taken, None

    def outcome_stats(self) -> dict:
        """The per-episode row's stats: the loop's counters and, with grounding, its ``perception`` block."""
        out: dict = dict(self.stats)
        if self.grounding is not None:
            out["perception"] = self.grounding.summary()
        out.update(self.maker.episode_stats())  # the maker's own counters (vlm_* requests, tokens, cost)
        return out
