"""An OpenAI-compatible chat-completions client (standard library HTTP), with bounded retries, a
concurrency limit, the record/replay cache and token/cost accounting.

``ChatClient.complete(messages)`` returns the reply text with its cache key; failures after the
retries raise :class:`~evaltool.errors.VLMError` with the status and a short, key-free reason. The API
key is read from the environment when a request is sent; any occurrence of it in a server's error
text is replaced by ``***`` before that text reaches a message.
"""

from __future__ import annotations

import base64
import http.client
import json
import os
import threading
import time
import urllib.parse
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from evaltool.agent.vlm.cache import ResponseCache, request_key
from evaltool.agent.vlm.config import VLMClientConfig, price_of
from evaltool.errors import VLMError

RETRY_STATUS = frozenset({408, 409, 429, 500, 502, 503, 504})


@dataclass
class Usage:
    """Token and cost accounting (counts; tokens; USD). ``price_known`` is false when a paid request's
    model had no entry in the price table (its cost is then counted as 0)."""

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
        name = self.config.api_key_env
        if not name:
            return None
        key = os.environ.get(name)
        if not key:
            raise VLMError(f"environment variable {name} (api_key_env) is not set; set it to the API key, "
                           "or api_key_env: '' for a server without a key")
        return key

    def _redact(self, text: str) -> str:
        name = self.config.api_key_env
        key = os.environ.get(name) if name else None
        return text.replace(key, "***") if key else text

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
                if 200 <= status < 300:
                    try:
                        reply = json.loads(data.decode("utf-8"))
                    except (UnicodeDecodeError, ValueError):
                        reply = None
                    if not isinstance(reply, dict) or not reply.get("choices"):
                        self.usage.failures += 1
                        raise VLMError(f"{where}: HTTP {status} with a body that is not a chat completion: "
                                       f"{self._redact(data[:200].decode('utf-8', 'replace'))!r}")
                    return reply
                text = self._redact(data[:300].decode("utf-8", "replace")).strip()
                last = f"HTTP {status}: {text}"
                if status not in RETRY_STATUS:
                    self.usage.failures += 1
                    raise VLMError(f"{where}: {last}")
                retry_after = headers.get("retry-after")
            if attempt < cfg.max_retries:
                self._wait(attempt, retry_after)
        self.usage.failures += 1
        raise VLMError(f"{where}: failed after {cfg.max_retries + 1} tries; last: {last}")

    # --- the public call -------------------------------------------------------------------------
    def request_key(self, messages: list[dict[str, Any]]) -> str:
        return request_key(self.config.model, messages, self.config.params())

    def complete(self, messages: list[dict[str, Any]]) -> ChatReply:
        """The assistant text for ``messages``, from the cache or the server (per ``cache_mode``)."""
        cfg = self.config
        params = cfg.params()
        key = request_key(cfg.model, messages, params)
        reply, cached = None, False
        if self.cache is not None and self.cache.reads:
            reply = self.cache.get(key)
            cached = reply is not None
            if reply is None and self.cache.mode == "replay-only":
                self.usage.failures += 1
                raise VLMError(f"cache_mode replay-only: no cached reply for request {key[:16]} "
                               f"(model {cfg.model})", path=self.cache.path(key))
        if reply is None:
            reply = self._send({"model": cfg.model, "messages": messages, **params})
            self.usage.requests += 1
            if self.cache is not None and self.cache.writes:
                self.cache.put(key, cfg.model, messages, params, reply)
        else:
            self.usage.cached += 1
        try:
            text = reply["choices"][0]["message"]["content"] or ""
        except (KeyError, IndexError, TypeError):
            self.usage.failures += 1
            raise VLMError(f"reply {key[:16]} has no choices[0].message.content") from None
        usage = reply.get("usage") or {}
        pt, ct = int(usage.get("prompt_tokens") or 0), int(usage.get("completion_tokens") or 0)
        if not cached:
            self.usage.prompt_tokens += pt
            self.usage.completion_tokens += ct
            if self._price is None:
                self.usage.price_known = False
            else:
                self.usage.cost_usd += (pt * self._price[0] + ct * self._price[1]) / 1e6
        return ChatReply(str(text), key, cached, pt, ct)
