"""``sparsenav-<maker>``: SparseNav's geometric loop (METHOD.md "The loop", steps 1, 5 and 6).

Each action's depth updates the obstacle map M_G (step 1). At each decision the configured candidate
set C_t is built (step 5) and the decision maker named in the config picks one (or stops); A* and
the :class:`~evaltool.geometry.follower.PathFollower` execute it with discrete actions and the
candidate is marked visited (step 6). The loop does not know which maker it runs: a privileged one
(``privileged = True``) gets the simulator's geodesic distance through the decision context, every
other maker gets ``None`` there. No semantics yet (steps 2-4): scope ``none``.

Choices where METHOD.md is silent (ours, config fields): the map is updated after every action, not
only at decisions; a decision whose candidate yields no action (unreachable, already there) counts as
idle, and after ``max_idle_decisions`` in a row the agent turns ``idle_turns`` times to see more.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from evaltool.agent.configs import build_dataclass
from evaltool.agent.decision import DECISION_MAKERS, DecisionContext, DecisionMaker
from evaltool.agent.policy import POLICIES, EpisodeHooks, EpisodeOutcome, Policy
from evaltool.data.actions import Action
from evaltool.errors import ConfigError, GeometryError
from evaltool.geometry.config import CandidateConfig, FollowerConfig, MapConfig

SEMANTIC_SCOPES = ("none",)


@dataclass(frozen=True)
class SparseNavConfig:
    """Attributes:
    candidate_set: the candidate-set axis, a name of ``CANDIDATE_SETS`` (``frontier``, ``local``,
        ``frontier+front``, ``frontier+front+sides``).
    decision_maker: a name of ``DECISION_MAKERS``.
    decision_maker_config: mapping validated against that maker's config (``None``: its defaults).
    semantic_scope: semantic grounding; only ``none`` exists yet.
    map: M_G settings; ``None``: ``MapConfig`` defaults with the preset's agent height (z_max),
        agent radius (inflation) and depth range.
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
    decision_maker: str = "oracle"
    decision_maker_config: Any = None
    semantic_scope: str = "none"
    map: MapConfig | None = None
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
        if self.semantic_scope not in SEMANTIC_SCOPES:
            raise ConfigError(f"semantic_scope = {self.semantic_scope!r}: only {', '.join(SEMANTIC_SCOPES)} is implemented")
        for name in ("initial_turns", "max_idle_decisions", "idle_turns"):
            if getattr(self, name) < (0 if name == "initial_turns" else 1):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected a count >= {0 if name == 'initial_turns' else 1}")


def candidate_dicts(candidates) -> list[dict[str, Any]]:
    """JSON-ready candidates for the log: id, kind, position (3, m), visited, projected."""
    return [{"id": int(c.id), "kind": c.kind.value, "position": [float(v) for v in c.position],
             "visited": bool(c.visited), "projected": bool(c.projected)} for c in candidates]


class _Episode:
    """The state of one episode of the loop (map, ids, follower) and its actions."""

    def __init__(self, policy: SparseNavPolicy, env, maker: DecisionMaker):
        from evaltool.geometry.candidates import CandidateIds
        from evaltool.geometry.follower import PathFollower
        from evaltool.geometry.obstacle_map import ObstacleMap

        cfg, preset = policy.config, env.preset
        self.cfg, self.env, self.maker = cfg, env, maker
        self.omap = ObstacleMap(policy.map_config(preset))
        self.ids = CandidateIds(cfg.candidates.id_match_radius)
        base = cfg.follower or FollowerConfig()
        self.follower = PathFollower(replace(base, forward_step=preset.forward_step, turn_angle_deg=preset.turn_angle_deg))
        self.goal_distance = (lambda pts: env.distance_to_goal(np.asarray(pts, dtype=float).reshape(-1, 3))) if maker.privileged else None
        self.stats: Counter = Counter()

    def act(self, action: Action) -> None:
        obs = self.env.step(action)
        self.omap.update(obs)

    def turn(self, n: int) -> None:
        for _ in range(n):
            if self.env.done:
                return
            self.act(Action.LEFT)

    def context(self, index: int, candidates: list) -> DecisionContext:
        from evaltool.geometry.render import RenderConfig, render_bev

        p, th, omap, cfg = self.env.plane_position, self.env.heading, self.omap, self.cfg
        bev_cfg = RenderConfig(view=cfg.bev_view, size=cfg.bev_size)
        return DecisionContext(
            episode=self.env.episode, index=index, step=self.env.num_actions, agent_plane=p, heading=th,
            candidates=candidates, omap=omap, bev=lambda: render_bev(omap, p, th, candidates, (), bev_cfg).image,
            goal_distance=self.goal_distance,
        )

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

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return (*DECISION_MAKERS.get(self.config.decision_maker).stand_ins,
                "semantics: none (no instruction manager, trigger, segmentation or landmark memory yet)")

    def describe(self) -> dict:
        from evaltool.agent.configs import to_plain

        d = super().describe()
        d["config"]["decision_maker_config"] = to_plain(self.maker_config)
        return {**d, "decision_maker": self.config.decision_maker, "candidate_set": self.config.candidate_set,
                "semantic_scope": self.config.semantic_scope}

    def map_config(self, preset) -> MapConfig:
        if self.config.map is not None:
            return self.config.map
        return MapConfig(z_max=preset.agent_height, agent_radius=preset.agent_radius,
                         min_depth=max(0.05, preset.min_depth), max_depth=preset.max_depth)

    def run_episode(self, env, hooks: EpisodeHooks) -> EpisodeOutcome:
        maker = DECISION_MAKERS.get(self.config.decision_maker)(self.maker_config)
        maker.reset(env.episode)
        ep = _Episode(self, env, maker)
        ep.omap.update(env.reset())
        ep.turn(self.config.initial_turns)
        index, idle = 0, 0
        while not env.done:
            cands = ep.candidates()
            ctx = ep.context(index, cands)
            d = maker.decide(ctx)
            chosen = next((c for c in cands if c.id == d.candidate_id), None)
            hooks.on_decision(index, candidates=candidate_dicts(cands), candidate_id=d.candidate_id, rationale=d.rationale,
                              target=None if chosen is None else chosen.position, stop=d.stop,
                              decision_maker=maker.name, bev=ctx.bev)
            index += 1
            if d.stop:
                env.act(Action.STOP)
                return EpisodeOutcome("stop", index, dict(ep.stats))
            taken, reason = ep.execute(chosen, index) if chosen is not None else (0, None)
            if reason:
                hooks.on_decision(index, candidates=[], candidate_id=None, rationale=reason, stop=True,
                                  decision_maker=maker.name)
                env.act(Action.STOP)
                return EpisodeOutcome("stop", index + 1, dict(ep.stats))
            idle = idle + 1 if taken == 0 else 0
            if idle >= self.config.max_idle_decisions:
                ep.stats["idle-turns"] += 1
                ep.turn(self.config.idle_turns)
                idle = 0
        return EpisodeOutcome("step-limit", index, dict(ep.stats))


class SparseNavOraclePolicy(SparseNavPolicy):
    """``sparsenav-oracle``: the loop with the privileged oracle decision maker."""

    name = "sparsenav-oracle"

    def __init__(self, config: SparseNavConfig | None = None):
        cfg = config or SparseNavConfig()
        if cfg.decision_maker != "oracle":
            raise ConfigError(f"policy sparsenav-oracle runs the oracle decision maker, not {cfg.decision_maker!r}; "
                              "use policy sparsenav to pick another")
        super().__init__(cfg)


POLICIES.add("sparsenav-oracle", SparseNavOraclePolicy)
