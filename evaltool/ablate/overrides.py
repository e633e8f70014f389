"""``evaltool ablate --set KEY=VALUE``: ``policy_config`` overrides for every row of every table, merged
into each table's base after its own ``base_set`` (a row's ``set`` still wins). ``KEY`` may be dotted
(``decision_maker_config.client.base_url``); ``VALUE`` is read as YAML (``3``, ``true``, ``[256, 256]``,
text otherwise). The typical use: the same tables with a decision maker that reads images
(``--set decision_maker=vlm``), so rows whose axis ``language-rules`` cannot see are measured.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from typing import Any

import yaml

from evaltool.ablate.suite import merge_mappings
from evaltool.agent.policy import make_policy
from evaltool.errors import ConfigError, RegistryError


def parse_sets(items: Sequence[str]) -> dict[str, Any]:
    """The nested mapping of ``KEY=VALUE`` items (later items win)."""
    out: dict[str, Any] = {}
    for item in items:
        key, eq, raw = item.partition("=")
        parts = key.strip().split(".")
        if not eq or not all(p.strip() and p.strip().isidentifier() for p in parts):
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE with KEY a policy_config field (dotted for a "
                              "nested one, e.g. decision_maker_config.client.model=gpt-5)")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            raise ConfigError(f"--set {key}: the value {raw!r} is not valid YAML") from None
        node = out
        for p in parts[:-1]:
            nxt = node.get(p.strip())
            if not isinstance(nxt, dict):
                nxt = node[p.strip()] = {}
            node = nxt
        node[parts[-1].strip()] = value
    return out


def apply_sets(tables, overrides: dict[str, Any]):
    """``tables`` with ``overrides`` merged into each base's ``policy_config``, checked now against each
    base's policy (an unknown field or name is an error before any run starts, never a MISSING row)."""
    if not overrides:
        return list(tables)
    out = []
    for t in tables:
        base = copy.deepcopy(t.base)
        base["policy_config"] = merge_mappings(base.get("policy_config") or {}, overrides)
        policy = str(base.get("policy", "reference"))
        try:
            make_policy(policy, base["policy_config"])
        except (ConfigError, RegistryError) as e:
            raise ConfigError(f"--set: {e.message} (table {t.id}, base policy {policy})", path=t.path) from None
        out.append(dataclasses.replace(t, base=base))
    return out
