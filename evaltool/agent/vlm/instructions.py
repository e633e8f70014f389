"""``llm``: an instruction manager that asks a chat model to split the instruction into steps with
their landmark labels (the ``instructions`` prompt), through the same client and record/replay cache
as the ``vlm`` decision maker.

The model gives each step's text and labels; the motion verb, relation and direction of each step
come from the ``rules`` parser of that step's text. A reply that is not valid gets one repair request;
a second bad reply or a failed request falls back to the ``rules`` decomposition of the whole
instruction, counted in :attr:`LLMInstructionManager.fallbacks` (never a crash; a set-up no request
can get past, e.g. a ``replay-only`` miss or a refused key, is an error).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from evaltool.agent.task import SubGoal
from evaltool.agent.vlm.client import ChatClient
from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.agent.vlm.prompts import load_prompt
from evaltool.agent.vlm.reply import ReplyError, parse_steps
from evaltool.agent.vlm.setup import VLMSetupError, preflight
from evaltool.errors import ConfigError, VLMError
from evaltool.perception.instructions import (
    INSTRUCTION_MANAGERS,
    InstructionManager,
    RulesInstructionManager,
    _check_text,
    parse_clause,
)


@dataclass(frozen=True)
class LLMManagerConfig:
    """Attributes:
    client: the chat-completions client (server, model, key variable, cache, prices).
    """

    client: VLMClientConfig = field(default_factory=VLMClientConfig)

    def __post_init__(self):
        try:
            preflight(self.client, sends=True)
        except ConfigError as exc:
            raise ConfigError(f"client.{exc.message}") from None


@INSTRUCTION_MANAGERS.register("llm")
class LLMInstructionManager(InstructionManager):
    """Sub-goals from a chat model's split of the instruction (see the module)."""

    name = "llm"
    Config = LLMManagerConfig
    privileged = False
    stand_ins = ()

    def __init__(self, config: LLMManagerConfig | None = None):
        if config is None:
            raise ConfigError("instruction manager llm needs a client config (client: base_url, model, ...)")
        self.config = config
        self.client = ChatClient(config.client)
        self.prompt = load_prompt("instructions")
        self.fallbacks = 0
        self.last_cache_key: str | None = None

    def _steps(self, text: str) -> list[tuple[str, tuple[str, ...]]]:
        msgs = [{"role": "system", "content": self.prompt.system},
                {"role": "user", "content": self.prompt.render_user(instruction=text)}]
        reply = self.client.complete(msgs, self.prompt.tag)
        self.last_cache_key = reply.cache_key
        try:
            return parse_steps(reply.text)
        except ReplyError as exc:
            fix = self.prompt.render_repair(problem=str(exc))
            again = self.client.complete([*msgs, {"role": "assistant", "content": reply.text}, {"role": "user", "content": fix}],
                                         self.prompt.tag)
            self.last_cache_key = again.cache_key
            return parse_steps(again.text)

    def decompose(self, text: str, truth=None) -> tuple[SubGoal, ...]:
        text = _check_text(text)
        try:
            steps = self._steps(text)
        except VLMSetupError:
            raise
        except (ReplyError, VLMError):
            self.fallbacks += 1
            return RulesInstructionManager().decompose(text)
        out = []
        for step, labels in steps:
            parsed = parse_clause(step)
            out.append(replace(parsed, landmarks=tuple(lab.lower() for lab in labels)))
        return tuple(out)
