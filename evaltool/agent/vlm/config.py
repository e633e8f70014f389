"""Settings of the VLM client (one dataclass; every field with its unit)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from evaltool.errors import ConfigError

CACHE_MODES = ("off", "record", "replay", "replay-only")


@dataclass(frozen=True)
class VLMClientConfig:
    """Attributes:
    base_url: the server's OpenAI-compatible API root, e.g. ``https://api.openai.com/v1`` or
        ``http://127.0.0.1:11434/v1`` (Ollama); ``/chat/completions`` is appended.
    model: the model name the server knows (e.g. ``gpt-4o``, ``qwen2.5vl:7b``).
    api_key_env: name of the environment variable holding the API key; ``""`` sends no key (local
        servers). The key itself is never a config value.
    timeout_s: socket timeout of one request (s).
    max_retries: retries after a timeout, connection error, HTTP 429 or 5xx (count; 0 = none).
    backoff_s: wait before the first retry (s); doubled each retry, capped by ``backoff_max_s``; a
        ``Retry-After`` header (s) is honoured up to the cap.
    backoff_max_s: longest wait between tries (s).
    max_concurrency: requests in flight at once per process and server (count).
    temperature: sampling temperature sent with every request (unitless).
    max_tokens: the reply's token budget sent with every request (tokens).
    json_mode: send ``response_format = {"type": "json_object"}`` (bool; some servers refuse it).
    image_detail: OpenAI ``detail`` of each image (``low``, ``high``, ``auto``).
    cache_mode: ``off`` (always call), ``record`` (call, store every reply), ``replay`` (cache first,
        call and store on a miss) or ``replay-only`` (a miss is an error: reproduces a cached run for free).
    cache_dir: folder of the record/replay cache (``~`` expanded); required unless ``cache_mode`` is ``off``.
    prices: USD per million tokens by model name, ``{model: {input: x, output: y}}``; a model not
        listed costs 0 and the accounting says its price is unknown.
    image_tokens: prompt tokens one image is estimated to cost in the dry run (tokens).
    """

    base_url: str = "http://127.0.0.1:8000/v1"
    model: str = ""
    api_key_env: str = "OPENAI_API_KEY"
    timeout_s: float = 60.0
    max_retries: int = 3
    backoff_s: float = 1.0
    backoff_max_s: float = 30.0
    max_concurrency: int = 4
    temperature: float = 0.0
    max_tokens: int = 400
    json_mode: bool = True
    image_detail: str = "auto"
    cache_mode: str = "replay"
    cache_dir: str = "~/.cache/evaltool/vlm"
    prices: Any = None
    image_tokens: int = 765

    def __post_init__(self):
        if not self.base_url.startswith(("http://", "https://")):
            raise ConfigError(f"base_url = {self.base_url!r}: expected an http:// or https:// URL")
        if not self.model:
            raise ConfigError("model is empty: name the model the server serves (e.g. gpt-4o)")
        if self.api_key_env and not self.api_key_env.replace("_", "").isalnum():
            raise ConfigError("api_key_env is not an environment variable name (value not shown, in case it is a key): "
                              "name the variable that holds the key; the key itself never goes in a config")
        for name in ("timeout_s", "backoff_max_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected > 0 s")
        if self.backoff_s < 0:
            raise ConfigError(f"backoff_s = {self.backoff_s!r}: expected >= 0 s")
        if self.max_retries < 0:
            raise ConfigError(f"max_retries = {self.max_retries!r}: expected a count >= 0")
        if self.max_concurrency < 1:
            raise ConfigError(f"max_concurrency = {self.max_concurrency!r}: expected a count >= 1")
        if self.max_tokens < 1 or self.image_tokens < 0:
            raise ConfigError(f"max_tokens = {self.max_tokens!r}, image_tokens = {self.image_tokens!r}: expected >= 1 and >= 0 tokens")
        if not 0 <= self.temperature <= 2:
            raise ConfigError(f"temperature = {self.temperature!r}: expected 0..2")
        if self.image_detail not in ("low", "high", "auto"):
            raise ConfigError(f"image_detail = {self.image_detail!r}: expected low, high or auto")
        if self.cache_mode not in CACHE_MODES:
            raise ConfigError(f"cache_mode = {self.cache_mode!r}: expected one of {', '.join(CACHE_MODES)}")
        if self.cache_mode != "off" and not self.cache_dir:
            raise ConfigError(f"cache_mode = {self.cache_mode!r} needs cache_dir (a folder)")
        price_of(self, self.model)  # validates the table

    def params(self) -> dict[str, Any]:
        """The sampling parameters sent with (and hashed into the cache key of) every request."""
        p: dict[str, Any] = {"temperature": self.temperature, "max_tokens": self.max_tokens}
        if self.json_mode:
            p["response_format"] = {"type": "json_object"}
        return p


def price_of(cfg: VLMClientConfig, model: str) -> tuple[float, float] | None:
    """(input, output) USD per million tokens of ``model`` from ``cfg.prices``; ``None`` when unlisted."""
    table = cfg.prices
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ConfigError(f"prices = {table!r}: expected a mapping model -> {{input, output}} (USD per million tokens)")
    for name, entry in table.items():
        ok = isinstance(entry, dict) and set(entry) == {"input", "output"} and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0 for v in entry.values())
        if not ok:
            raise ConfigError(f"prices.{name} = {entry!r}: expected {{input: USD/Mtok >= 0, output: USD/Mtok >= 0}}")
    entry = table.get(model)
    return None if entry is None else (float(entry["input"]), float(entry["output"]))
