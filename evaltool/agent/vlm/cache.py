"""The record/replay cache of VLM replies: one plain JSON file per request, keyed by content.

The key is the SHA-256 of the canonical JSON of (model, messages, sampling parameters, prompt tag);
images travel inside the messages as base64 data URLs, so their bytes are part of the key, and a
prompt's new version misses every entry of the old one. An entry is written to a
temporary file in the same folder and renamed into place (``os.replace``), so several processes can
share one cache and a reader never sees half an entry. An entry that does not parse, or whose stored
key is not its file name's, is reported (``corrupt`` count and a warning) and treated as a miss; it is
overwritten by the next reply recorded under that key. Nothing secret is stored: no headers, and
the API key is masked (``***``) in the whole entry, the server's reply included. An entry reads as
what the model was asked (the prompt tag, the texts as sent, ``<image_url>`` for each image) and what
it replied.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.agent.vlm.setup import VLMSetupError
from evaltool.errors import FileSystemError
from evaltool.io.files import write_atomic
from evaltool.secrets import redact_obj

log = logging.getLogger(__name__)
ENTRY_VERSION = 2


def request_key(model: str, messages: list[dict[str, Any]], params: dict[str, Any], prompt: str = "") -> str:
    """Content hash (hex SHA-256) of a request (and the tag of the prompt it was built from);
    independent of dict key order."""
    blob = json.dumps({"model": model, "messages": messages, "params": params, "prompt": prompt}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def _summary(messages: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The messages without image bytes (what a person reading an entry wants to see)."""
    out = []
    for m in messages:
        content = m.get("content")
        if isinstance(content, list):
            parts = [p.get("text", "") if p.get("type") == "text" else f"<{p.get('type')}>" for p in content]
            out.append({"role": m.get("role"), "content": parts})
        else:
            out.append({"role": m.get("role"), "content": content})
    return out


@dataclass
class CacheStats:
    """Counts of one cache's use in this process: hits, misses, writes, corrupt entries seen."""

    hits: int = 0
    misses: int = 0
    writes: int = 0
    corrupt: int = 0


class ResponseCache:
    """Plain-file reply cache under ``root`` (``<root>/<key[:2]>/<key>.json``)."""

    def __init__(self, root, mode: str):
        self.root = Path(os.path.expanduser(str(root)))
        self.mode = mode
        self.stats = CacheStats()

    @property
    def reads(self) -> bool:
        return self.mode in ("replay", "replay-only")

    @property
    def writes(self) -> bool:
        return self.mode in ("record", "replay")

    def path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        """The stored response of ``key`` (the server's JSON body), or ``None`` on a miss or a corrupt entry."""
        p = self.path(key)
        try:
            raw = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            self.stats.misses += 1
            return None
        except OSError as exc:
            raise VLMSetupError(f"cannot read the cache entry: {exc.strerror}", path=p) from None
        try:
            entry = json.loads(raw)
            ok = isinstance(entry, dict) and entry.get("key") == key and isinstance(entry.get("response"), dict)
        except ValueError:
            ok = False
        if not ok:
            self.stats.corrupt += 1
            self.stats.misses += 1
            log.warning("%s: corrupt VLM cache entry (not JSON, or its key is not its file name); ignored", p)
            return None
        self.stats.hits += 1
        return entry["response"]

    def put(self, key: str, model: str, messages: list[dict[str, Any]], params: dict[str, Any],
            response: dict[str, Any], prompt: str = "") -> Path:
        """Store ``response`` under ``key`` atomically (the key masked everywhere in the entry)."""
        p = self.path(key)
        entry = redact_obj({"version": ENTRY_VERSION, "key": key, "prompt": prompt, "model": model, "params": params,
                            "messages": _summary(messages), "response": response})
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(p, json.dumps(entry, ensure_ascii=False, indent=1))
        except (OSError, FileSystemError) as exc:
            why = exc.message if isinstance(exc, FileSystemError) else exc.strerror
            raise VLMSetupError(f"cannot write the cache entry ({why}): the reply was paid for and cannot be "
                                "recorded; free or fix the cache folder and resume the run", path=p) from None
        self.stats.writes += 1
        return p
