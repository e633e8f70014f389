"""Settings of the VLM client (one dataclass; every field with its unit), validated as values here
and against this machine (key, cache folder) by :func:`evaltool.agent.vlm.setup.preflight`."""

from __future__ import annotations

import math
import urllib.parse
from dataclasses import dataclass
from typing import Any

from evaltool.errors import ConfigError

CACHE_MODES = ("off", "record", "replay", "replay-only")

#: (what is expected, low, high) of each numeric field, bounds included except the low one of ``_OPEN_LOW``
_RANGES: dict[str, tuple[str, float, float]] = {
    "timeout_s": ("> 0 and <= 3600 s", 0.0, 3600.0),
    "backoff_s": (">= 0 and <= 600 s", 0.0, 600.0),
    "backoff_max_s": ("> 0 and <= 3600 s", 0.0, 3600.0),
    "max_retries": ("a count 0..20", 0, 20),
    "max_concurrency": ("a count 1..256", 1, 256),
    "max_tokens": ("1..1000000 tokens", 1, 1_000_000),
    "image_tokens": ("0..1000000 tokens", 0, 1_000_000),
    "temperature": ("0..2", 0.0, 2.0),
}
_OPEN_LOW = ("timeout_s", "backoff_max_s")
_TEXT_FIELDS = ("base_url", "model", "api_key_env", "image_detail", "cache_mode", "cache_dir")


def _yaml_hint(name: str, value: Any) -> str:
    """Why a YAML boolean or null is not the text ``name`` wants, and the fix."""
    if value is None:
        fix = " (a bare ~ is null in YAML: quote the path, e.g. '~/.cache/evaltool/vlm')" if name == "cache_dir" else ""
        return f"{name} is null (an empty value, null or ~): expected text{fix}"
    word = "true (an unquoted true is a boolean)" if value else "false (an unquoted false is a boolean)"
    fix = {"api_key_env": "write api_key_env: '' to send no key, or the name of the variable that holds it",
           "cache_mode": f"write one of {', '.join(CACHE_MODES)} (cache_mode: false is read as off)"}
    return f"{name} is the boolean {word}: {fix.get(name, 'quote the text')}"


@dataclass(frozen=True)
class VLMClientConfig:
    """Attributes:
    base_url: the server's OpenAI-compatible API root, e.g. ``https://api.openai.com/v1`` or
        ``http://127.0.0.1:11434/v1`` (Ollama); ``/chat/completions`` is appended. No credentials,
        query or fragment (the key goes in the variable ``api_key_env`` names).
    model: the model name the server knows (e.g. ``gpt-4o``, ``qwen2.5vl:7b``).
    api_key_env: name of the environment variable holding the API key; ``""`` sends no key (local
        servers). The key itself is never a config value.
    timeout_s: socket timeout of one request (s; > 0, <= 3600).
    max_retries: retries after a timeout, connection error, HTTP 408/409/429 or 5xx (count 0..20).
    backoff_s: wait before the first retry (s, 0..600); doubled each retry, capped by ``backoff_max_s``; a
        ``Retry-After`` header (s) is honoured up to the cap.
    backoff_max_s: longest wait between tries (s; > 0, <= 3600, >= ``backoff_s``).
    max_concurrency: requests in flight at once per process and server (count 1..256).
    temperature: sampling temperature sent with every request (0..2).
    max_tokens: the reply's token budget sent with every request (tokens, 1..10^6).
    json_mode: send ``response_format = {"type": "json_object"}`` (bool; some servers refuse it).
    image_detail: OpenAI ``detail`` of each image (``low``, ``high``, ``auto``).
    cache_mode: ``off`` (always call), ``record`` (call, store every reply), ``replay`` (cache first,
        call and store on a miss) or ``replay-only`` (a miss is an error: reproduces a cached run for free).
        ``false`` (a boolean) is read as ``off``.
    cache_dir: folder of the record/replay cache (``~`` expanded); required unless ``cache_mode`` is ``off``.
    prices: USD per million tokens by model name, ``{model: {input: x, output: y}}`` (finite, >= 0);
        a model not listed costs 0 and the accounting says its price is unknown.
    image_tokens: prompt tokens one image is estimated to cost in the dry run (tokens, 0..10^6).
    """

    base_url: Any = "http://127.0.0.1:8000/v1"
    model: Any = ""
    api_key_env: Any = "OPENAI_API_KEY"
    timeout_s: float = 60.0
    max_retries: int = 3
    backoff_s: float = 1.0
    backoff_max_s: float = 30.0
    max_concurrency: int = 4
    temperature: float = 0.0
    max_tokens: int = 400
    json_mode: bool = True
    image_detail: Any = "auto"
    cache_mode: Any = "replay"
    cache_dir: Any = "~/.cache/evaltool/vlm"
    prices: Any = None
    image_tokens: int = 765

    def __post_init__(self):
        if self.cache_mode is False:  # `cache_mode: false`: what was meant is off
            object.__setattr__(self, "cache_mode", "off")
        for name in _TEXT_FIELDS:
            value = getattr(self, name)
            if name == "cache_dir" and value is None and self.cache_mode == "off":
                object.__setattr__(self, name, "")
            elif value is None or isinstance(value, bool):
                raise ConfigError(_yaml_hint(name, value))
            elif not isinstance(value, str):
                raise ConfigError(f"{name} = {value!r}: expected text")
        _check_url(self.base_url)
        if not self.model.strip():
            raise ConfigError("model is empty: name the model the server serves (e.g. gpt-4o)")
        if self.api_key_env and not (self.api_key_env.replace("_", "").isalnum() and self.api_key_env.isascii()
                                     and not self.api_key_env[0].isdigit()):
            raise ConfigError("api_key_env is not an environment variable name (value not shown, in case it is a key): "
                              "name the variable that holds the key; the key itself never goes in a config")
        for name, (expected, low, high) in _RANGES.items():
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and low <= v <= high
            if not ok or (name in _OPEN_LOW and v == low):
                raise ConfigError(f"{name} = {v!r}: expected {expected}")
        if self.backoff_s > self.backoff_max_s:
            raise ConfigError(f"backoff_s = {self.backoff_s!r} > backoff_max_s = {self.backoff_max_s!r}: "
                              "the first wait cannot exceed the longest")
        if self.image_detail not in ("low", "high", "auto"):
            raise ConfigError(f"image_detail = {self.image_detail!r}: expected low, high or auto")
        if self.cache_mode not in CACHE_MODES:
            raise ConfigError(f"cache_mode = {self.cache_mode!r}: expected one of {', '.join(CACHE_MODES)}")
        if self.cache_mode != "off" and not self.cache_dir.strip():
            raise ConfigError(f"cache_mode = {self.cache_mode!r} needs cache_dir (a folder)")
        price_of(self, self.model)  # validates the table

    def params(self) -> dict[str, Any]:
        """The sampling parameters sent with (and hashed into the cache key of) every request."""
        p: dict[str, Any] = {"temperature": self.temperature, "max_tokens": self.max_tokens}
        if self.json_mode:
            p["response_format"] = {"type": "json_object"}
        return p


def _check_url(url: str) -> None:
    """An http(s) URL with a host, a valid port, and nothing that is not sent or must not be stored."""
    head = f"base_url = {url!r}"
    if not url.startswith(("http://", "https://")):
        raise ConfigError(f"{head}: expected an http:// or https:// URL")
    bad = next((c for c in url if c.isspace() or ord(c) < 0x20 or ord(c) == 0x7F), None)
    if bad is not None:
        raise ConfigError(f"{head}: holds whitespace or a control character ({bad!r}); remove it")
    u = urllib.parse.urlsplit(url)
    if u.username is not None or u.password is not None:
        raise ConfigError("base_url holds credentials (user:password@; the URL is not shown): put the key in the "
                          "variable api_key_env names")
    if u.query or u.fragment:
        raise ConfigError("base_url has a query or fragment (?... or #...; the URL is not shown, it may hold a key): "
                          "give the API root only, e.g. https://api.openai.com/v1")
    if not u.hostname:
        raise ConfigError(f"{head}: no host name")
    try:
        u.port  # noqa: B018  (raises on a port that is not a number in 0..65535)
    except ValueError:
        raise ConfigError(f"{head}: the port is not a number in 1..65535") from None
    if u.port == 0:
        raise ConfigError(f"{head}: the port is not a number in 1..65535")


def price_of(cfg: VLMClientConfig, model: str) -> tuple[float, float] | None:
    """(input, output) USD per million tokens of ``model`` from ``cfg.prices``; ``None`` when unlisted."""
    table = cfg.prices
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ConfigError(f"prices = {table!r}: expected a mapping model -> {{input, output}} (USD per million tokens)")
    for name, entry in table.items():
        if not isinstance(name, str):
            raise ConfigError(f"prices has the key {name!r}, not a model name (YAML reads unquoted yes/no/on/off "
                              "as booleans and bare numbers as numbers): quote it")
        ok = isinstance(entry, dict) and set(entry) == {"input", "output"} and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0 for v in entry.values())
        if not ok:
            raise ConfigError(f"prices.{name} = {entry!r}: expected {{input: USD/Mtok >= 0, output: USD/Mtok >= 0}}, finite")
    entry = table.get(model)
    return None if entry is None else (float(entry["input"]), float(entry["output"]))
