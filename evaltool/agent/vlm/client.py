"""An OpenAI-compatible chat-completions client (standard library HTTP), with bounded retries, a
concurrency limit, the record/replay cache and token/cost accounting.

``ChatClient.complete(messages)`` returns the reply text with its cache key; failures after the
retries raise :class:`~evaltool.errors.VLMError` with the status and a short, key-free reason; a
failure no request can get past (authentication refused, a server never reached, a ``replay-only``
miss, the key) raises :class:`~evaltool.agent.vlm.setup.VLMSetupError`, which stops the run. The API
key is read from the environment when a request is sent and registered with
:mod:`evaltool.secrets`: every occurrence of it in a reply (a 200 that echoes the Authorization
header included), an error body (masked before it is shortened) or an exception text is replaced by
``***`` before that text reaches a message, a cache entry or a decision.
"""

from __future__ import annotations

import base64
import http.client
import json
import threading
import time
import urllib.parse
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from evaltool.agent.vlm.cache import ResponseCache, request_key
from evaltool.agent.vlm.config import VLMClientConfig, price_of
from evaltool.agent.vlm.setup import VLMSetupError, read_key
from evaltool.errors import VLMError
from evaltool.secrets import redact, redact_obj

RETRY_STATUS = frozenset({408, 409, 429, 500, 502, 503, 504})
#: statuses no retry or later request gets past: the key, the permission, the URL or model name
SETUP_STATUS = {401: "the server refused the API key", 403: "the key may not use this model or endpoint",
                404: "no such endpoint or model: check base_url and model"}
#: servers that answered at least once in this process (a transport failure of one never reached is a set-up error)
_REACHED: set[str] = set()


@dataclass
class Usage:
    """Token and cost accounting (counts; tokens; USD). ``decisions`` counts the decisions a maker made
    (``fallbacks`` of them by its fallback); ``price_known`` is false when a paid request's model had no
    entry in the price table (its cost is then counted as 0)."""

    decisions: int = 0
    requests: int = 0
    cached: int = 0
    retries: int = 0
    failures: int = 0
    repairs: int = 0
    fallbacks: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    price_known: bool = True

    def add(self, other: Usage) -> None:
        for k, v in asdict(other).items():
            if k == "price_known":
                self.price_known = self.price_known and v
            else:
                setattr(self, k, getattr(self, k) + v)

    def as_dict(self, prefix: str = "vlm_") -> dict[str, Any]:
        d = asdict(self)
        d["cost_usd"] = round(d["cost_usd"], 6)
        return {prefix + k: v for k, v in d.items()}


@dataclass(frozen=True)
class ChatReply:
    """One completion: its text, cache key, whether it came from the cache, and its token usage."""

    text: str
    cache_key: str
    from_cache: bool
    prompt_tokens: int
    completion_tokens: int


def png_data_url(image: np.ndarray) -> str:
    """An RGB (or grey) uint8 image as a ``data:image/png;base64,...`` URL (lossless, deterministic)."""
    import cv2

    arr = np.ascontiguousarray(np.asarray(image))
    if arr.dtype != np.uint8 or arr.ndim not in (2, 3):
        raise VLMError(f"an image for the VLM must be (H, W[, 3]) uint8, found {arr.shape} {arr.dtype}")
    bgr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR) if arr.ndim == 3 else arr
    ok, buf = cv2.imencode(".png", bgr)
    if not ok:
        raise VLMError(f"could not encode a {arr.shape} image as PNG")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def user_message(text: str, images: list[np.ndarray] = (), detail: str = "auto") -> dict[str, Any]:
    """A user message of text followed by images (OpenAI ``image_url`` parts)."""
    parts: list[dict[str, Any]] = [{"type": "text", "text": text}]
    parts += [{"type": "image_url", "image_url": {"url": png_data_url(im), "detail": detail}} for im in images]
    return {"role": "user", "content": parts}


_SEMAPHORES: dict[tuple[str, int], threading.BoundedSemaphore] = {}
_SEM_LOCK = threading.Lock()


def _semaphore(base_url: str, n: int) -> threading.BoundedSemaphore:
    with _SEM_LOCK:
        return _SEMAPHORES.setdefault((base_url, n), threading.BoundedSemaphore(n))


class ChatClient:
    """Sends chat-completions requests for one config; ``usage`` accumulates over its life."""

    def __init__(self, config: VLMClientConfig, *, sleep=time.sleep):
        self.config = config
        self.cache = None if config.cache_mode == "off" else ResponseCache(config.cache_dir, config.cache_mode)
        self.usage = Usage()
        self._sleep = sleep
        u = urllib.parse.urlsplit(config.base_url.rstrip("/"))
        self._https = u.scheme == "https"
        self._host = u.hostname or ""
        self._port = u.port
        self._path = (u.path or "") + "/chat/completions"
        self._sem = _semaphore(config.base_url, config.max_concurrency)
        self._price = price_of(config, config.model)

    # --- the key ---------------------------------------------------------------------------------
    def _key(self) -> str | None:
        """The key (``None``: none), checked as a header value; never part of any message."""
        return read_key(self.config.api_key_env)

    @staticmethod
    def _redact(text: str) -> str:
        return redact(text)

    # --- one HTTP request ------------------------------------------------------------------------
    def _post(self, body: bytes) -> tuple[int, dict[str, str], bytes]:
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        key = self._key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        cls = http.client.HTTPSConnection if self._https else http.client.HTTPConnection
        conn = cls(self._host, self._port, timeout=self.config.timeout_s)
        try:
            conn.request("POST", self._path, body=body, headers=headers)
            resp = conn.getresponse()
            return resp.status, {k.lower(): v for k, v in resp.getheaders()}, resp.read()
        except (ValueError, UnicodeError) as exc:  # e.g. http.client refusing a header value: its text holds it
            raise VLMSetupError(f"the request could not be sent: {type(exc).__name__}: {redact(str(exc))}") from None
        finally:
            conn.close()

    def _wait(self, attempt: int, retry_after: str | None) -> None:
        cfg = self.config
        wait = cfg.backoff_s * (2 ** attempt)
        if retry_after:
            try:
                wait = max(wait, float(retry_after))
            except ValueError:
                pass
        self._sleep(min(wait, cfg.backoff_max_s))

    def _send(self, payload: dict[str, Any]) -> dict[str, Any]:
        """POST with retries; the parsed JSON body of a 2xx reply."""
        cfg = self.config
        body = json.dumps(payload).encode("utf-8")
        where = f"{cfg.base_url.rstrip('/')}/chat/completions (model {cfg.model})"
        last = ""
        for attempt in range(cfg.max_retries + 1):
            if attempt:
                self.usage.retries += 1
            retry_after = None
            with self._sem:
                try:
                    status, headers, data = self._post(body)
                except TimeoutError:
                    last = f"no reply within {cfg.timeout_s:g} s"
                    status = None
                except (ConnectionError, OSError, http.client.HTTPException) as exc:
                    last = f"connection failed: {type(exc).__name__}: {self._redact(str(exc))}"
                    status = None
            if status is not None:
                _REACHED.add(cfg.base_url)
                text = redact(data.decode("utf-8", "replace"))  # masked first, then shortened
                if 200 <= status < 300:
                    try:
                        reply = json.loads(data.decode("utf-8"))
                    except (UnicodeDecodeError, ValueError):
                        reply = None
                    if not isinstance(reply, dict) or not reply.get("choices"):
                        self.usage.failures += 1
                        raise VLMError(f"{where}: HTTP {status} with a body that is not a chat completion: {text[:200]!r}")
                    return redact_obj(reply)
                last = f"HTTP {status}: {' '.join(text[:300].split())}"
                if status in SETUP_STATUS:
                    self.usage.failures += 1
                    raise VLMSetupError(f"{where}: {last} ({SETUP_STATUS[status]})")
                if status not in RETRY_STATUS:
                    self.usage.failures += 1
                    raise VLMError(f"{where}: {last}")
                retry_after = headers.get("retry-after")
            if attempt < cfg.max_retries:
                self._wait(attempt, retry_after)
        self.usage.failures += 1
        message = f"{where}: failed after {cfg.max_retries + 1} tries; last: {last}"
        if status is None and cfg.base_url not in _REACHED:  # never answered: not a passing hiccup
            raise VLMSetupError(f"{message} (the server never answered in this run: is it running, is base_url right?)")
        raise VLMError(message)

    # --- the public call -------------------------------------------------------------------------
    def request_key(self, messages: list[dict[str, Any]], prompt: str = "") -> str:
        return request_key(self.config.model, messages, self.config.params(), prompt)

    def complete(self, messages: list[dict[str, Any]], prompt: str = "") -> ChatReply:
        """The assistant text for ``messages`` (built from the prompt tagged ``prompt``), from the cache
        or the server (per ``cache_mode``)."""
        cfg = self.config
        params = cfg.params()
        key = request_key(cfg.model, messages, params, prompt)
        reply, cached = None, False
        if self.cache is not None and self.cache.reads:
            reply = self.cache.get(key)
            cached = reply is not None
            if reply is None and self.cache.mode == "replay-only":
                self.usage.failures += 1
                raise VLMSetupError(f"cache_mode replay-only: no cached reply for request {key[:16]} "
                                    f"(model {cfg.model}, prompt {prompt or '-'}): the cache does not hold this run's "
                                    "requests (record it, or use cache_mode: replay)", path=self.cache.path(key))
        if reply is None:
            reply = self._send({"model": cfg.model, "messages": messages, **params})
            self.usage.requests += 1
            if self.cache is not None and self.cache.writes:
                self.cache.put(key, cfg.model, messages, params, reply, prompt)
        else:
            self.usage.cached += 1
            reply = redact_obj(reply)
        try:
            text = reply["choices"][0]["message"]["content"] or ""
        except (KeyError, IndexError, TypeError):
            self.usage.failures += 1
            raise VLMError(f"reply {key[:16]} has no choices[0].message.content") from None
        pt, ct = _tokens(reply, "prompt_tokens"), _tokens(reply, "completion_tokens")
        if not cached:
            self.usage.prompt_tokens += pt
            self.usage.completion_tokens += ct
            if self._price is None:
                self.usage.price_known = False
            else:
                self.usage.cost_usd += (pt * self._price[0] + ct * self._price[1]) / 1e6
        return ChatReply(redact(str(text)), key, cached, pt, ct)


def _tokens(reply: dict[str, Any], name: str) -> int:
    """A reply's ``usage.<name>`` as a count (0 when absent or not a count >= 0)."""
    usage = reply.get("usage")
    v = usage.get(name) if isinstance(usage, dict) else None
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else 0
