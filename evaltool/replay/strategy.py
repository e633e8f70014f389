"""Replay strategies: a YAML file naming the components a replay runs, validated like a run config.

A strategy is the ``policy_config`` of a SparseNav run (the same field and component names:
``decision_maker``, ``candidate_set``, ``semantic_scope``, and the perception fields where they exist)
plus a row label. Unknown keys, wrong types and unknown component names are one
:class:`~evaltool.errors.ConfigError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.agent.policy import make_policy  # the agent package registers every policy and maker
from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError, EvaltoolError
from evaltool.io.files import why_missing
from evaltool.io.yamlfiles import load_yaml_mapping

#: the policies whose config a strategy may use (SparseNav's loop; the reference policy has no decisions)
STRATEGY_POLICIES = ("sparsenav", "sparsenav-oracle")


@dataclass(frozen=True)
class StrategyConfig:
    """One strategy file.

    Attributes:
        label: the row name in tables; empty: the file's stem.
        policy: ``sparsenav`` (or ``sparsenav-oracle``); its config is validated as in ``evaltool run``.
        policy_config: the policy's config mapping (``SparseNavConfig`` fields, e.g. ``decision_maker``,
            ``decision_maker_config``, ``candidate_set``, ``semantic_scope``); ``None``: its defaults.
        decisions: run the decision maker at each decision point (false: geometry (M_G and the candidate
            set) and perception only; no agreement is reported, privileged makers need no truth).
    """

    label: str = ""
    policy: str = "sparsenav"
    policy_config: Any = None
    decisions: bool = True

    def __post_init__(self):
        if self.policy not in STRATEGY_POLICIES:
            raise ConfigError(f"policy = {self.policy!r}: a replay strategy runs {' or '.join(STRATEGY_POLICIES)}")


@dataclass(frozen=True)
class Strategy:
    """A validated strategy: its label, the file it came from, and the SparseNav policy it configures."""

    label: str
    path: str
    config: StrategyConfig
    policy: Any  # evaltool.agent.sparsenav.SparseNavPolicy

    @property
    def sparsenav(self):
        """The ``SparseNavConfig``."""
        return self.policy.config

    def describe(self) -> dict[str, Any]:
        d = self.policy.describe()
        return {"label": self.label, "file": self.path, "decisions": self.config.decisions, "policy": d["policy"],
                "config": d["config"], "stand_ins": list(self.stand_ins)}

    @property
    def stand_ins(self) -> tuple[str, ...]:
        return tuple(self.policy.stand_ins) if self.config.decisions else tuple(
            s for s in self.policy.stand_ins if not s.startswith("decision maker"))


def strategy_from_mapping(doc: Any, *, path: str | Path | None = None, label: str = "") -> Strategy:
    """A strategy from a mapping (a parsed YAML file); errors name ``path``."""
    cfg = build_dataclass(StrategyConfig, doc, path=path)
    try:
        policy = make_policy(cfg.policy, cfg.policy_config, path=path)
    except EvaltoolError as exc:  # e.g. an unknown component name (RegistryError), said without the file
        if exc.path is not None:
            raise
        raise ConfigError(f"policy_config: {exc.message}", path=path) from None
    name = cfg.label or label or (Path(path).stem if path else "strategy")
    return Strategy(label=name, path=str(path or ""), config=cfg, policy=policy)


def load_strategy(path: str | Path) -> Strategy:
    """Read and validate one strategy YAML file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(why_missing(p, "no such strategy file"), path=p)
    return strategy_from_mapping(load_yaml_mapping(p, "the strategy"), path=p)


def check_labels(strategies: list[Strategy]) -> None:
    """Two strategies with one label would share a table row: refused."""
    seen: dict[str, str] = {}
    for s in strategies:
        if s.label in seen:
            raise ConfigError(f"strategy label {s.label!r} is used twice (also by {seen[s.label]}); set label: in one", path=s.path)
        seen[s.label] = s.path
