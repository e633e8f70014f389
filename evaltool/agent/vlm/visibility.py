"""A VLM visibility judgement for the triggers: "is any queried landmark visible in this frame?"

:class:`VLMVisibilityJudge` has the ``judge(obs, labels) -> {label: bool}`` of the privileged
visibility stand-in (:class:`evaltool.perception.visibility.VisibilityModel`) and asks the chat
model instead (the ``trigger`` prompt, JSON ``{"labels", "visible", "ground"}``) with the frame's
RGB, through the same client and record/replay cache as the ``vlm`` maker. The truth a trigger's
precision/recall is scored against (``visible``) still comes from the stand-in it wraps, when given.
A reply that stays invalid after one repair, or a failed request, judges nothing visible and is
counted in :attr:`VLMVisibilityJudge.failures`; a set-up no request can get past (a ``replay-only``
miss, a refused key, ...) is an error.
"""

from __future__ import annotations

from evaltool.agent.vlm.client import ChatClient, user_message
from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.agent.vlm.prompts import load_prompt
from evaltool.agent.vlm.reply import ReplyError, parse_trigger
from evaltool.agent.vlm.setup import VLMSetupError
from evaltool.errors import PerceptionError, VLMError


class VLMVisibilityJudge:
    """The chat model's visibility judgement (see the module); ``truth``: an optional stand-in whose
    ``visible`` gives the truth for trigger precision/recall."""

    privileged = False

    def __init__(self, client: VLMClientConfig, truth=None):
        self.client = ChatClient(client)
        self.truth_model = truth
        self.prompt = load_prompt("trigger")
        self.failures = 0
        self.last_ground = False

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return ()

    def reset(self, episode_id: str, truth) -> None:
        if self.truth_model is not None:
            self.truth_model.reset(episode_id, truth)

    def visible(self, obs, labels):
        if self.truth_model is None:
            raise PerceptionError("the VLM visibility judge has no truth model to score triggers against")
        return self.truth_model.visible(obs, labels)

    def judge(self, obs, labels) -> dict[str, bool]:
        labels = [str(lab) for lab in labels]
        out = dict.fromkeys(labels, False)
        self.last_ground = False
        if not labels:
            return out
        if getattr(obs, "rgb", None) is None:
            raise PerceptionError("the VLM visibility judge needs the RGB frame (the simulator must render RGB)")
        msgs = [{"role": "system", "content": self.prompt.system},
                user_message(self.prompt.render_user(labels=", ".join(labels)), [obs.rgb], self.client.config.image_detail)]
        tag = self.prompt.tag
        try:
            reply = self.client.complete(msgs, tag)
            try:
                r = parse_trigger(reply.text, labels)
            except ReplyError as exc:
                fix = {"role": "user", "content": self.prompt.render_repair(problem=str(exc))}
                r = parse_trigger(self.client.complete([*msgs, {"role": "assistant", "content": reply.text}, fix], tag).text, labels)
        except VLMSetupError:
            raise
        except (ReplyError, VLMError):
            self.failures += 1
            return out
        if r.visible:
            for lab in r.labels:
                out[next(q for q in labels if q.lower() == lab.lower())] = True
        self.last_ground = bool(r.ground and r.visible)
        return out
