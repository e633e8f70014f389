"""A VLM visibility judgement for the triggers: "is any queried landmark visible in this frame?"

:class:`VLMVisibilityJudge` has the ``judge(obs, labels) -> {label: bool}`` of the privileged
visibility stand-in (:class:`evaltool.perception.visibility.VisibilityModel`) and asks the chat
model instead (the ``trigger`` prompt, JSON ``{"labels", "visible", "ground"}``) with the frame's
RGB, through the same client and record/replay cache as the ``vlm`` maker. It is not privileged:
it gets the frame without its instance image and never the ground truth; the truth a trigger's
precision/recall is scored against comes from the privileged stand-in, which the grounding step
holds apart from it (:class:`~evaltool.perception.step.Grounding`). A reply that stays invalid after one repair, or a failed request, judges nothing visible and is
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
    """The chat model's visibility judgement (see the module)."""

    privileged = False

    def __init__(self, client: VLMClientConfig):
        self.client = ChatClient(client)
        self.prompt = load_prompt("trigger")
        self.failures = 0
        self.last_ground = False

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return ()

    def reset(self, episode_id: str) -> None:
        """A new episode (the judge keeps no per-episode state besides its counters)."""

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
