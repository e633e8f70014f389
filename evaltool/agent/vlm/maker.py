"""``vlm``: the decision maker of the paper's step 5 as a chat-completions request.

Each decision sends the BEV render (first image), the last k RGB frames of E_t (the loop's
``frame_memory``), the sub-instruction list with progress marks, the candidates with their ids and
egocentric positions, and the localized landmarks; the reply is JSON ``{"candidate", "rationale",
"subinstruction_done", "stop"}``. A reply that does not parse or names a candidate not offered gets one
repair request; a second bad reply, or a request that fails after the client's retries, is a recorded
failure and the decision is the fallback maker's (``language-rules`` by default), never a crash. A
set-up no request can get past (:class:`~evaltool.agent.vlm.setup.VLMSetupError`: the key refused, a
server never reached, a ``replay-only`` cache miss, a cache that cannot be written) is an error that
stops the run: a cached run must reproduce exactly or say why not, and a broken set-up must not pass
for a fallback run.

With ``dry_run`` nothing is sent: each request is built, its size estimated (text characters / 4,
``image_tokens`` per image, ``max_tokens`` for the reply) and priced, and the fallback decides, and
checks for a stop on the way (``check_stop``), exactly as it does alone: a dry run's predictions are
the fallback's own run's, so its rows give the bill of a real run along that trajectory before it is
paid for.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionContext, DecisionMaker
from evaltool.agent.language_rules import landmarks_of
from evaltool.agent.vlm.client import ChatClient, Usage, user_message
from evaltool.agent.vlm.config import VLMClientConfig, price_of
from evaltool.agent.vlm.prompts import load_prompt
from evaltool.agent.vlm.reply import ReplyError, parse_decision
from evaltool.agent.vlm.setup import VLMSetupError, preflight
from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError, VLMError
from evaltool.geometry.egocentric import to_egocentric


@dataclass(frozen=True)
class VLMMakerConfig:
    """Attributes:
    client: the chat-completions client (server, model, key variable, cache, prices).
    fallback: the decision maker (a name of ``DECISION_MAKERS``, not privileged) used when the
        VLM's reply stays invalid after one repair or the request fails.
    fallback_config: mapping for the fallback's config (``None``: its defaults).
    send_bev: send the BEV render as the first image (bool).
    max_frames: at most this many of the loop's last-k frames are sent (count; 0 = none).
    dry_run: send nothing; estimate each request's tokens and cost and let the fallback decide (bool).
    """

    client: VLMClientConfig = field(default_factory=VLMClientConfig)
    fallback: str = "language-rules"
    fallback_config: Any = None
    send_bev: bool = True
    max_frames: int = 4
    dry_run: bool = False

    def __post_init__(self):
        cls = DECISION_MAKERS.get(self.fallback)
        if cls.privileged or self.fallback == "vlm":
            raise ConfigError(f"fallback = {self.fallback!r}: expected a non-privileged maker other than vlm")
        if not 0 <= self.max_frames <= 64:
            raise ConfigError(f"max_frames = {self.max_frames!r}: expected a count 0..64")
        try:
            preflight(self.client, sends=not self.dry_run)
        except ConfigError as exc:
            raise ConfigError(f"client.{exc.message}") from None


def _ego(points, agent, heading) -> np.ndarray:
    return to_egocentric(np.asarray(points, dtype=float).reshape(-1, 2), agent, heading)


def _where(e) -> str:
    fwd = f"{abs(e[0]):.1f} m {'ahead' if e[0] >= 0 else 'behind'}"
    side = f"{abs(e[1]):.1f} m {'left' if e[1] >= 0 else 'right'}"
    return f"{fwd}, {side}"


def describe_progress(sub_goals, progress) -> str:
    if not sub_goals:
        return "(no sub-instructions)"
    lines = []
    for i, s in enumerate(sub_goals):
        if progress is None:
            mark = "-"
        elif i in progress.completed or i < progress.active:
            mark = "[done]"
        elif i == progress.active:
            mark = "[current]"
        else:
            mark = "[next]"
        lines.append(f"{mark} {i + 1}. {s.text}")
    return "\n".join(lines)


def describe_candidates(cands, agent, heading) -> str:
    if not cands:
        return "(none: you may only stop)"
    ego = _ego([c.plane for c in cands], agent, heading)
    return "\n".join(f"{c.id}: {c.kind.value}, {_where(e)}{' (visited)' if c.visited else ''}"
                     for c, e in zip(cands, ego, strict=True))


def describe_images(bev: bool, frames: int) -> str:
    """What the images after the text are, in order."""
    cams = (f"the {frames} most recent camera frames, oldest first" if frames > 1
            else "the most recent camera frame" if frames else "")
    if bev:
        return f"Images: the BEV, then {cams}." if cams else "Image: the BEV (no camera frames)."
    return f"Images: {cams} (no BEV)." if frames > 1 else f"Image: {cams} (no BEV)." if frames else "No images this turn."


def describe_landmarks(memory, agent, heading) -> str:
    if not memory:
        return "(none yet)"
    ego = _ego([m.plane for m in memory], agent, heading)
    return "\n".join(f"{m.label}: {_where(e)}" for m, e in zip(memory, ego, strict=True))


@DECISION_MAKERS.register("vlm")
class VLMDecisionMaker(DecisionMaker):
    """The VLM decision maker (see the module)."""

    name = "vlm"
    Config = VLMMakerConfig
    privileged = False
    needs_rgb = True
    reads_bev = True
    stand_ins = ()

    def __init__(self, config: VLMMakerConfig | None = None):
        super().__init__(config)
        cfg = self.config
        self.client = ChatClient(cfg.client)
        fb = DECISION_MAKERS.get(cfg.fallback)
        fb_cfg = cfg.fallback_config if isinstance(cfg.fallback_config, fb.Config) else build_dataclass(
            fb.Config, cfg.fallback_config, where="decision_maker_config.fallback_config")
        self.fallback = fb(fb_cfg)
        self.prompt = load_prompt("decision")
        self.episode_usage = Usage()
        self.last_cache_key: str | None = None
        self._price = price_of(cfg.client, cfg.client.model)

    def reset(self, task) -> None:
        self.fallback.reset(task)
        self.episode_usage = Usage()

    # --- the request -----------------------------------------------------------------------------
    def messages(self, ctx: DecisionContext) -> list[dict[str, Any]]:
        """The chat messages of one decision (system prompt; user text, the BEV, the last frames)."""
        task, state = getattr(ctx, "task", None), getattr(ctx, "state", None)
        subs = tuple(getattr(task, "sub_goals", ()) or ())
        progress = getattr(state, "progress", None)
        agent, heading = np.asarray(ctx.agent_plane, dtype=float), float(ctx.heading)
        frames = [f.rgb for f in (getattr(state, "frames", ()) or ()) if getattr(f, "rgb", None) is not None]
        frames = frames[-self.config.max_frames:] if self.config.max_frames else []
        images = ([ctx.bev()] if self.config.send_bev and ctx.bev is not None else []) + frames
        progress_text = describe_progress(subs, progress) if subs else f"(one instruction) {getattr(task, 'instruction', '')}"
        user = self.prompt.render_user(
            progress=progress_text, candidates=describe_candidates(ctx.candidates, agent, heading),
            landmarks=describe_landmarks(landmarks_of(state), agent, heading), decision=ctx.index + 1, step=ctx.step,
            images=describe_images(len(images) > len(frames), len(frames)))
        return [{"role": "system", "content": self.prompt.system}, user_message(user, images, self.config.client.image_detail)]

    def _estimate(self, messages) -> None:
        text, images = 0, 0
        for m in messages:
            c = m["content"]
            if isinstance(c, str):
                text += len(c)
            else:
                for p in c:
                    if p["type"] == "text":
                        text += len(p["text"])
                    else:
                        images += 1
        pt = text // 4 + images * self.config.client.image_tokens
        ct = self.config.client.max_tokens
        u = Usage(requests=1, prompt_tokens=pt, completion_tokens=ct)
        if self._price is None:
            u.price_known = False
        else:
            u.cost_usd = (pt * self._price[0] + ct * self._price[1]) / 1e6
        self.episode_usage.add(u)

    def _ask(self, messages) -> tuple[str, str, bool]:
        before = Usage()
        before.add(self.client.usage)
        try:
            r = self.client.complete(messages, self.prompt.tag)
        finally:
            delta = Usage()
            delta.add(self.client.usage)
            for k in ("requests", "cached", "retries", "failures", "prompt_tokens", "completion_tokens"):
                setattr(delta, k, getattr(delta, k) - getattr(before, k))
            delta.cost_usd -= before.cost_usd
            self.episode_usage.add(delta)
        return r.text, r.cache_key, r.from_cache

    def _fallback(self, ctx: DecisionContext, why: str) -> Decision:
        self.episode_usage.fallbacks += 1
        d = self.fallback.decide(ctx)
        return Decision(d.candidate_id, stop=d.stop, subinstruction_complete=d.subinstruction_complete,
                        rationale=f"{why}; fallback {self.fallback.name}: {d.rationale}", cache_key=self.last_cache_key)

    def check_stop(self, ctx: DecisionContext) -> str | None:
        """In a dry run the fallback's own stop check (its trajectory, exactly); else none (the model
        is consulted only at decisions)."""
        return self.fallback.check_stop(ctx) if self.config.dry_run else None

    def decide(self, ctx: DecisionContext) -> Decision:
        msgs = self.messages(ctx)
        ids = [int(c.id) for c in ctx.candidates]
        self.last_cache_key = None
        self.episode_usage.decisions += 1
        if self.config.dry_run:
            self._estimate(msgs)
            return self._fallback(ctx, "dry run (nothing sent)")
        try:
            text, key, _ = self._ask(msgs)
            self.last_cache_key = key
            try:
                r = parse_decision(text, ids)
            except ReplyError as first:
                self.episode_usage.repairs += 1
                repair = {"role": "user", "content": self.prompt.render_repair(problem=str(first), ids=", ".join(map(str, ids)) or "(none offered)")}
                text2, key, _ = self._ask([*msgs, {"role": "assistant", "content": text}, repair])
                self.last_cache_key = key
                try:
                    r = parse_decision(text2, ids)
                except ReplyError as second:
                    self.episode_usage.failures += 1
                    return self._fallback(ctx, f"VLM reply invalid after one repair ({second})")
        except VLMSetupError:
            raise
        except VLMError as exc:
            return self._fallback(ctx, f"VLM request failed ({exc.message})")
        return Decision(r.candidate, stop=r.stop, rationale=r.rationale, subinstruction_complete=r.subinstruction_done,
                        cache_key=self.last_cache_key)

    def episode_stats(self) -> dict[str, Any]:
        """This episode's accounting for the per-episode row (``vlm_*`` keys; ``vlm_est_*`` in a dry run)."""
        prefix = "vlm_est_" if self.config.dry_run else "vlm_"
        return self.episode_usage.as_dict(prefix)
