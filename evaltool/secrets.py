"""Secrets this process holds (API keys read from the environment), masked in every text that can
reach a file or the terminal.

A component that reads a secret registers it (:func:`register_secret`); :func:`redact` replaces every
registered secret in a text by ``***``, and :func:`redact_obj` does the same in every string of a
JSON-like value. Besides the exact text, the forms a secret takes inside JSON (``\\/`` and other
escapes) and inside a URL (percent-encoding) are masked. The error boundary of the command line and
the run folder's error records pass their texts through :func:`redact`.
"""

from __future__ import annotations

import json
import threading
import urllib.parse
from typing import Any

MASK = "***"
_LOCK = threading.Lock()
_SECRETS: set[str] = set()


def _forms(secret: str) -> set[str]:
    escaped = {json.dumps(secret)[1:-1], json.dumps(secret, ensure_ascii=False)[1:-1]}
    return {secret, *escaped, *(e.replace("/", "\\/") for e in escaped), secret.replace("/", "\\/"),
            urllib.parse.quote(secret, safe=""), urllib.parse.quote_plus(secret)}


def register_secret(secret: str | None) -> None:
    """Mask ``secret`` from now on (``None`` or empty: nothing)."""
    if not secret:
        return
    with _LOCK:
        _SECRETS.update(f for f in _forms(secret) if f)


def redact(text: str) -> str:
    """``text`` with every registered secret (in any of its forms) replaced by ``***``."""
    if not _SECRETS or not isinstance(text, str):
        return text
    with _LOCK:
        secrets = sorted(_SECRETS, key=len, reverse=True)
    for s in secrets:
        if s in text:
            text = text.replace(s, MASK)
    return text


def redact_obj(obj: Any) -> Any:
    """A copy of a JSON-like value with :func:`redact` applied to every string (keys included)."""
    if isinstance(obj, str):
        return redact(obj)
    if isinstance(obj, dict):
        return {redact(k) if isinstance(k, str) else k: redact_obj(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [redact_obj(v) for v in obj]
    return obj
