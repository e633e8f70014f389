"""Ablation tables from YAML and their rows resolved to run configs.

The paper's tables ship with the package (``evaltool/ablate/tables/<table>.yaml``): ``evaltool ablate
semantic`` runs one by name, ``evaltool ablate --list`` lists them; any other table is given as a file.

A table file:

```yaml
table: waypoints                      # the table's id (file names under reports/out/tables/)
title: Waypoint candidate sets        # caption
base: base.yaml                       # a run config (file, relative to this one, or a mapping)
base_set: {}                          # policy_config overrides for every row of this table
splits:                               # each row runs on each split
  - {benchmark: gen-r2r, split: val_unseen, metrics: [sr, spl, ne, osr]}
default: frontier+front+sides         # the row every other row is compared against
paper_source: "SparseNav paper, ..."  # where the paper's values come from
rows:
  - name: local
    set: {candidate_set: local}       # policy_config overrides (fields of the policy's config)
    run: {}                           # run-level overrides (RunConfig fields), rarely needed
    paper: {sr: 0.291}                # the paper's values (rates as fractions, metres); with several
                                      # splits keyed by benchmark: {gen-r2r: {sr: ...}, gen-rxr: {...}}
```

A row whose ``run`` names another policy than the base does not inherit the base's
``policy_config``. :func:`resolve_table` turns each (row, split) into a :class:`RunSpec` or a
:class:`Missing` (a registered component that cannot be built here, e.g. one needing an extra).
Component names resolve through the registry their config field names (``evaltool.registry.component``):
whatever is registered is accepted, anything else is a typo.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.agent.policy import POLICIES, make_policy
from evaltool.configs import build_dataclass, text_value
from evaltool.errors import ConfigError, DataError, EvaltoolError, RegistryError
from evaltool.io.files import why_missing
from evaltool.io.outputs import check_plain_name
from evaltool.io.yamlfiles import load_yaml
from evaltool.metrics.registry import METRICS
from evaltool.registry import field_registry
from evaltool.runs.config import RunConfig, _episode_ids, _read_yaml

#: the paper's tables, shipped with the package
PACKAGED_TABLES = Path(__file__).resolve().parent / "tables"

_TABLE_KEYS = {"table", "title", "base", "base_set", "splits", "metrics", "default", "paper_source", "rows", "notes"}
_ROW_KEYS = {"name", "set", "run", "paper", "note"}
_SPLIT_KEYS = {"benchmark", "split", "metrics"}


@dataclass(frozen=True)
class SplitSpec:
    """One split a table is measured on, with the metrics shown for it."""

    benchmark: str
    split: str
    metrics: tuple[str, ...]

    @property
    def key(self) -> str:
        return f"{self.benchmark}/{self.split}"


@dataclass(frozen=True)
class Row:
    name: str
    set: dict[str, Any]
    run: dict[str, Any]
    paper: dict[str, dict[str, float]]  # by split key
    note: str = ""


@dataclass(frozen=True)
class Table:
    path: Path
    id: str
    title: str
    base: dict[str, Any]
    splits: tuple[SplitSpec, ...]
    default: str
    rows: tuple[Row, ...]
    paper_source: str = ""
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunSpec:
    """A resolved (row, split): the run config and, once the split is loaded, its identity."""

    table: str
    row: str
    split: SplitSpec
    config: Any  # RunConfig
    explicit: dict[str, Any]  # the merged mapping the table wrote (before defaults): the gate's key


@dataclass(frozen=True)
class Missing:
    """A (row, split) that cannot run yet, and why."""

    table: str
    row: str
    split: SplitSpec
    reason: str


@dataclass
class Resolved:
    table: Table
    cells: list[RunSpec | Missing] = field(default_factory=list)


def _metrics(value: Any, path: Path, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(m, str) for m in value):
        raise ConfigError(f"{where}: expected a non-empty list of metric names", path=path)
    for m in value:
        if m not in METRICS:
            raise ConfigError(f"{where}: unknown metric {m!r}; valid: {', '.join(METRICS.names())}", path=path)
    return tuple(value)


def _paper(value: Any, splits: tuple[SplitSpec, ...], path: Path, row: str) -> dict[str, dict[str, float]]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError("paper: expected {metric: value}", path=path, record=row)
    by_bench = {s.benchmark: s.key for s in splits}
    if len(splits) > 1 or (value and all(k in by_bench for k in value)):
        unknown = [k for k in value if k not in by_bench]
        if unknown:
            raise ConfigError(f"paper: {unknown[0]!r} is not a split of this table; key the values by benchmark: "
                              f"{', '.join(by_bench)}", path=path, record=row)
        groups = {by_bench[k]: v for k, v in value.items()}
    else:
        groups = {splits[0].key: value}
    out = {}
    for key, values in groups.items():
        if not isinstance(values, dict):
            raise ConfigError(f"paper[{key}]: expected {{metric: value}}", path=path, record=row)
        _metrics(list(values), path, f"row {row!r} paper")
        for m, v in values.items():
            _paper_value(m, v, path, row)
        out[key] = {m: float(v) for m, v in values.items()}
    return out


def _paper_value(metric: str, value: Any, path: Path, row: str) -> None:
    """A paper value: a finite number, a rate as a fraction in [0, 1], a distance or count >= 0."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ConfigError(f"paper.{metric} = {value!r}: expected a number (rates as fractions, metres)", path=path, record=row)
    if not math.isfinite(value):
        raise ConfigError(f"paper.{metric} = {value!r}: expected a finite number", path=path, record=row)
    rate = METRICS.get(metric).is_rate
    if rate and not 0.0 <= value <= 1.0:
        hint = f" ({value:g} % is {value / 100:g})" if 1.0 < value <= 100.0 else ""
        raise ConfigError(f"paper.{metric} = {value!r}: a rate must be a fraction in [0, 1]{hint}", path=path, record=row)
    if not rate and value < 0:
        raise ConfigError(f"paper.{metric} = {value!r}: expected a value >= 0", path=path, record=row)


def load_table(path: str | Path) -> Table:
    """A table file, validated (unknown keys, metrics, duplicate rows, a default that is a row)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(why_missing(p, "no such table file"), path=p)
    doc = load_yaml(p, "the ablation table")
    if not isinstance(doc, dict):
        raise ConfigError("expected a mapping (table, splits, rows, ...)", path=p)
    unknown = sorted(set(doc) - _TABLE_KEYS)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(_TABLE_KEYS))}", path=p)
    for key in ("table", "splits", "rows", "default"):
        if key not in doc:
            raise ConfigError(f"missing key {key!r}", path=p)
    _check_texts(doc, p)
    if not isinstance(doc["splits"], list) or not doc["splits"]:
        raise ConfigError("splits: expected a non-empty list of {benchmark, split, metrics}", path=p)
    check_plain_name(doc["table"], key="table", path=p)  # the reports' file names (tables/<table>.md, ...)
    default_metrics = doc.get("metrics")
    splits = []
    for i, s in enumerate(doc["splits"]):
        if not isinstance(s, dict) or set(s) - _SPLIT_KEYS or "benchmark" not in s:
            raise ConfigError(f"splits[{i}]: expected {{benchmark, split, metrics}}", path=p)
        ms = s.get("metrics", default_metrics)
        bench = check_plain_name(s["benchmark"], key=f"splits[{i}].benchmark", path=p)  # runs/<benchmark>.<split>/
        split = check_plain_name(s.get("split", "val_unseen"), key=f"splits[{i}].split", path=p)
        splits.append(SplitSpec(bench, split, _metrics(ms, p, f"splits[{i}].metrics")))
    splits_t = tuple(splits)
    base = doc.get("base") or {}
    if isinstance(base, str):
        base_path = (p.parent / base) if not Path(base).is_absolute() else Path(base)
        if not base_path.is_file():
            raise ConfigError(f"base: no such run config {base_path}", path=p)
        base = _read_yaml(base_path)
    if not isinstance(base, dict):
        raise ConfigError("base: expected a run config file name or mapping", path=p)
    base = copy.deepcopy(base)
    base_set = doc.get("base_set") or {}
    if not isinstance(base_set, dict):
        raise ConfigError("base_set: expected a mapping of policy_config overrides", path=p)
    if base_set:
        base["policy_config"] = merge_mappings(base.get("policy_config") or {}, base_set)
    if not isinstance(doc["rows"], list) or not doc["rows"]:
        raise ConfigError("rows: expected a non-empty list", path=p)
    rows, seen = [], set()
    for i, r in enumerate(doc["rows"]):
        if not isinstance(r, dict) or "name" not in r:
            raise ConfigError(f"rows[{i}]: expected a mapping with a name", path=p)
        bad = sorted(set(r) - _ROW_KEYS)
        if bad:
            raise ConfigError(f"unknown key {bad[0]!r}; valid keys: {', '.join(sorted(_ROW_KEYS))}", path=p, record=r["name"])
        name = check_plain_name(r["name"], key=f"rows[{i}].name", path=p)
        if name in seen:
            raise ConfigError("duplicate row name", path=p, record=name)
        seen.add(name)
        for key in ("set", "run"):
            if r.get(key) is not None and not isinstance(r[key], dict):
                raise ConfigError(f"{key}: expected a mapping", path=p, record=name)
        rows.append(Row(name, dict(r.get("set") or {}), dict(r.get("run") or {}), _paper(r.get("paper"), splits_t, p, name),
                        str(r.get("note") or "")))
    if str(doc["default"]) not in seen:
        raise ConfigError(f"default {doc['default']!r} is not a row; rows: {', '.join(r.name for r in rows)}", path=p)
    notes = doc.get("notes") or []
    return Table(p, str(doc["table"]), str(doc.get("title") or doc["table"]), base, splits_t, str(doc["default"]),
                 tuple(rows), str(doc.get("paper_source") or ""), tuple(str(n) for n in notes))


def _check_texts(doc: dict[str, Any], path: Path) -> None:
    """The table's text fields are text: a null or a boolean (``default: no`` in YAML 1.1, an empty
    ``name:``) is refused with the fix instead of becoming the name ``'None'`` or ``'True'``."""
    for key in ("table", "default", "title", "paper_source"):
        if key in doc and (key in ("table", "default") or doc[key] is not None):
            text_value(doc[key], key, path)
    notes = doc.get("notes")
    if notes is not None and not isinstance(notes, list):
        raise ConfigError(f"notes: expected a list of text, found {type(notes).__name__}", path=path)
    for i, note in enumerate(notes or []):
        text_value(note, f"notes[{i}]", path)
    for group, keys in (("splits", ("benchmark", "split")), ("rows", ("name", "note"))):
        entries = doc.get(group)
        for i, entry in enumerate(entries if isinstance(entries, list) else []):
            for key in keys:
                if isinstance(entry, dict) and key in entry and (key != "note" or entry[key] is not None):
                    text_value(entry[key], f"{group}[{i}].{key}", path)


def merge_mappings(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """``a`` with ``b`` merged in (nested mappings merged, everything else replaced)."""
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = merge_mappings(out[k], v) if isinstance(out.get(k), dict) and isinstance(v, dict) else copy.deepcopy(v)
    return out


def row_mapping(table: Table, row: Row, split: SplitSpec) -> dict[str, Any]:
    """The run-config mapping of one (row, split): base < row.run < the split, policy_config < row.set."""
    base = copy.deepcopy(table.base)
    if "policy" in row.run and row.run["policy"] != base.get("policy"):
        base.pop("policy_config", None)  # another policy: the base's policy config does not apply
        base.pop("candidates", None)
    m = merge_mappings(base, row.run)
    if row.set:
        m["policy_config"] = merge_mappings(m.get("policy_config") or {}, row.set)
    m["benchmark"], m["split"] = split.benchmark, split.split
    return m


def _check_policy_config(policy_cls, mapping: dict[str, Any], table: Table, row: Row) -> None:
    """The row's ``policy_config`` keys are fields of the policy's config and the components it names
    are registered (resolved through the registry each component field names); a typo raises."""
    pc = mapping.get("policy_config") or {}
    if not isinstance(pc, dict):
        raise ConfigError("policy_config: expected a mapping", path=table.path, record=row.name)
    config_cls = policy_cls.Config
    fields = {f.name for f in dataclasses.fields(config_cls)} if dataclasses.is_dataclass(config_cls) else set()
    for key, value in pc.items():
        if key not in fields:
            raise ConfigError(f"unknown policy_config key {key!r}; valid keys: {', '.join(sorted(fields))}",
                              path=table.path, record=row.name)
        registry = field_registry(config_cls, key)
        if registry is not None and value not in registry:
            raise ConfigError(f"policy_config.{key}: {registry.unknown_message(value)}", path=table.path, record=row.name)


def resolve_row(table: Table, row: Row, split: SplitSpec, *, datasets_root: str | None = None,
                manifest_dir: str | None = None, limit: int | None = None, success_distance: float | None = None,
                size: str | None = None) -> RunSpec | Missing:
    """The :class:`RunSpec` of (row, split), or :class:`Missing` with the reason; a typo (a name no
    registry holds, an unknown key) raises a ``ConfigError`` naming the file and the row."""
    mapping = row_mapping(table, row, split)
    explicit = copy.deepcopy(mapping)
    for k, v in (("datasets_root", datasets_root), ("manifest_dir", manifest_dir), ("limit", limit),
                 ("success_distance", success_distance), ("size", size)):
        if v is not None:
            mapping[k] = v
    mapping.setdefault("bootstrap", 0)  # the reports bootstrap from per-episode rows
    try:
        policy_cls = POLICIES.get(str(mapping.get("policy", "reference")))
    except RegistryError as exc:
        raise ConfigError(exc.message, path=table.path, record=row.name) from None
    _check_policy_config(policy_cls, mapping, table, row)
    cfg = build_dataclass(RunConfig, _episode_ids(mapping, path=table.path), path=table.path, where=f"rows[{row.name}]")
    try:
        make_policy(cfg.policy, cfg.policy_mapping())
    except ConfigError as exc:  # a bad value (a nested config's range, settings refused together): a typo
        raise ConfigError(exc.message, path=table.path, record=row.name) from None
    except EvaltoolError as exc:
        # every name the row uses is registered (checked above): the component cannot run here
        return Missing(table.id, row.name, split, exc.message)
    return RunSpec(table.id, row.name, split, cfg, explicit)


def resolve_table(table: Table, **options) -> Resolved:
    """Every (row, split) of ``table``, resolved (see :func:`resolve_row`)."""
    out = Resolved(table)
    for split in table.splits:
        for row in table.rows:
            out.cells.append(resolve_row(table, row, split, **options))
    return out


def packaged_tables() -> dict[str, tuple[Path, str]]:
    """Name -> (file, title) of every table shipped with the package (a YAML file with a ``table:`` key)."""
    out = {}
    for path in sorted(PACKAGED_TABLES.glob("*.yaml")):
        doc = load_yaml(path, "the ablation table")
        if isinstance(doc, dict) and "table" in doc:
            out[path.stem] = (path, str(doc.get("title", "")))
    return out


def table_file(spec: str | Path) -> Path:
    """A table given as a file (anything with a folder or a ``.yaml``/``.yml`` ending, or an existing
    path) or as the name of a packaged table."""
    path = Path(spec)
    if path.exists() or path.suffix in (".yaml", ".yml") or len(path.parts) != 1:
        return path
    tables = packaged_tables()
    if str(spec) not in tables:
        raise ConfigError(f"no packaged table named {str(spec)!r} and no such file; packaged tables: "
                          f"{', '.join(tables)} (evaltool ablate --list), or give a table file (.yaml)")
    return tables[str(spec)][0]


def load_tables(paths: list[str | Path]) -> list[Table]:
    """The tables of ``paths`` (files or packaged table names), refusing two that define one table id."""
    tables = [load_table(table_file(p)) for p in paths]
    ids = [t.id for t in tables]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise DataError(f"two table files define table {dup[0]!r}")
    return tables
