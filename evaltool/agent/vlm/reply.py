"""Parsing and validating the JSON replies the prompts ask for.

A reply may wrap its object in a Markdown code fence or surround it with prose; the first balanced
``{...}`` is taken. Each validator returns the parsed value or raises :class:`ReplyError` whose text
is what the repair request tells the model.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any


class ReplyError(ValueError):
    """A reply that cannot be used; ``str(exc)`` says why, in words fit for the repair request."""


def extract_json(text: str) -> dict[str, Any]:
    """The first JSON object in ``text`` (decoded from each ``{`` in turn)."""
    dec = json.JSONDecoder()
    start = text.find("{")
    while start != -1:
        try:
            obj, _ = dec.raw_decode(text, start)
        except ValueError:
            obj = None
        if isinstance(obj, dict):
            return obj
        start = text.find("{", start + 1)
    raise ReplyError(f"no JSON object found in the reply {text[:120]!r}")


def _bool(obj: dict[str, Any], key: str) -> bool:
    v = obj.get(key, False)
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false"):
        return v.lower() == "true"
    raise ReplyError(f'"{key}" must be true or false, found {v!r}')


@dataclass(frozen=True)
class DecisionReply:
    candidate: int | None
    rationale: str
    subinstruction_done: bool
    stop: bool


def parse_decision(text: str, ids: list[int]) -> DecisionReply:
    """A decision reply whose candidate is one of ``ids`` (or null with ``stop``)."""
    obj = extract_json(text)
    stop = _bool(obj, "stop")
    done = _bool(obj, "subinstruction_done")
    cand = obj.get("candidate")
    if isinstance(cand, str) and cand.strip().lstrip("-").isdigit():
        cand = int(cand.strip())
    if isinstance(cand, bool) or (cand is not None and not isinstance(cand, int)):
        raise ReplyError(f'"candidate" must be an integer id, found {cand!r}')
    if cand is None and not stop:
        raise ReplyError('"candidate" is null but "stop" is false: choose a candidate id or stop')
    if cand is not None and cand not in ids and not stop:
        raise ReplyError(f"candidate {cand} is not offered; the candidate ids are {ids}")
    if stop:
        cand = None
    rationale = obj.get("rationale", "")
    return DecisionReply(cand, str(rationale)[:500], done, stop)


@dataclass(frozen=True)
class TriggerReply:
    labels: tuple[str, ...]
    visible: bool
    ground: bool


def parse_trigger(text: str, queried: list[str]) -> TriggerReply:
    obj = extract_json(text)
    labels = obj.get("labels", [])
    if not isinstance(labels, list) or not all(isinstance(s, str) for s in labels):
        raise ReplyError(f'"labels" must be a list of strings, found {labels!r}')
    q = {s.lower() for s in queried}
    seen = tuple(s for s in labels if s.lower() in q)
    return TriggerReply(seen, _bool(obj, "visible"), _bool(obj, "ground"))


def parse_steps(text: str) -> list[tuple[str, tuple[str, ...]]]:
    """The ``llm`` instruction manager's steps: (text, landmark labels) in order, at least one."""
    obj = extract_json(text)
    steps = obj.get("steps")
    if not isinstance(steps, list) or not steps:
        raise ReplyError('"steps" must be a non-empty list')
    out = []
    for i, s in enumerate(steps):
        if not isinstance(s, dict) or not isinstance(s.get("text"), str) or not s["text"].strip():
            raise ReplyError(f"step {i} needs a non-empty \"text\"")
        lms = s.get("landmarks", [])
        if not isinstance(lms, list) or not all(isinstance(x, str) for x in lms):
            raise ReplyError(f'step {i}: "landmarks" must be a list of strings')
        out.append((s["text"].strip(), tuple(x.strip() for x in lms if x.strip())))
    return out
