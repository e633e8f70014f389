"""The regression gate: run folders' metrics against a committed baseline, per-metric tolerances from
the baseline's bootstrap CIs.

A baseline (``reports/baseline.json``) holds, per run (keyed by benchmark, split and the config the
table wrote, so it survives default changes elsewhere), the episode ids and for each gated metric the
value, its 95% bootstrap CI and the tolerance: the CI's half-width (at least :data:`MIN_TOLERANCE`).
A run regresses when a metric is worse than the baseline's by more than its tolerance, on the
baseline's episodes. Writing the baseline is explicit (``--update``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.errors import DataError
from evaltool.reports.ablation import (
    aggregate,
    fmt_value,
    load_run_data,
    metric_info,
    metric_label,
    row_value,
)

BASELINE_SCHEMA = 1
#: metrics the gate checks when the rows have them
GATED = ("sr", "spl", "ne", "osr", "ndtw", "trigger_precision", "trigger_recall", "loc_error")
#: the smallest tolerance (absolute; rates as fractions, distances in m): float noise, not a margin
MIN_TOLERANCE = 1e-9
_KEY_SKIP = {"benchmark", "split", "limit", "episodes", "datasets_root", "manifest_dir", "bootstrap", "out", "overwrite"}


def run_key(manifest: dict[str, Any]) -> str:
    """The gate's name for a run: benchmark/split and the config as written (not defaults)."""
    ds = manifest.get("dataset") or {}
    explicit = (manifest.get("ablation") or {}).get("explicit_config")
    if explicit is None:
        cfg = manifest.get("config") or {}
        explicit = {k: cfg.get(k) for k in ("policy", "policy_config", "candidates", "max_steps", "seed", "depth_noise",
                                            "success_distance") if cfg.get(k) is not None}
    body = json.dumps({k: v for k, v in explicit.items() if k not in _KEY_SKIP}, sort_keys=True, separators=(",", ":"))
    return f"{ds.get('benchmark')}/{ds.get('split')} {body}"


def _metrics_of(rows: dict[str, dict[str, Any]], n_boot: int) -> dict[str, dict[str, Any]]:
    out = {}
    for m in GATED:
        value, ci, n = aggregate(list(rows.values()), m, n_boot=n_boot)
        if value is None or ci is None:
            continue
        out[m] = {"value": value, "ci95": list(ci), "n": n, "tolerance": max((ci[1] - ci[0]) / 2, MIN_TOLERANCE)}
    return out


def baseline_entry(run_dir: str | Path, n_boot: int = 2000) -> tuple[str, dict[str, Any]]:
    data = load_run_data(run_dir)
    return run_key(data.manifest), {
        "rows": (data.manifest.get("ablation") or {}).get("rows", [Path(run_dir).name]),
        "config_hash": data.manifest.get("config_hash"),
        "success_distance": data.definition["success_distance"],
        "episodes": sorted(data.rows, key=_id_order),
        "successes": {e: row_value(r, "sr") for e, r in sorted(data.rows.items(), key=lambda kv: _id_order(kv[0]))},
        "metrics": _metrics_of(data.rows, n_boot),
    }


def _id_order(eid: str):
    return (0, int(eid), "") if eid.isdigit() else (1, 0, eid)


def write_baseline(path: str | Path, run_dirs: list[str | Path], n_boot: int = 2000) -> dict[str, Any]:
    if Path(path).is_dir():
        raise DataError("the baseline path is a folder: give a file name such as reports/baseline.json", path=path)
    runs = {}
    for d in run_dirs:
        key, entry = baseline_entry(d, n_boot)
        if key in runs:
            raise DataError(f"two run folders have the same config ({key}); give each once", path=d)
        runs[key] = entry
    doc = {"schema": BASELINE_SCHEMA, "kind": "evaltool.baseline",
           "tolerance": "per metric: half-width of the baseline's 95% bootstrap CI over its episodes",
           "runs": dict(sorted(runs.items()))}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    from evaltool.runs.folder import write_atomic

    write_atomic(Path(path), json.dumps(doc, indent=1) + "\n")
    return doc


def read_baseline(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise DataError("no baseline file: write one with `evaltool regress --update --baseline FILE RUN...`", path=p)
    from evaltool.io.jsonfiles import loads

    try:
        doc = loads(p.read_text())  # a key given twice is an error here too
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON at line {exc.lineno}: {exc.msg}", path=p) from None
    if not isinstance(doc, dict) or doc.get("kind") != "evaltool.baseline" or not isinstance(doc.get("runs"), dict):
        raise DataError("not an evaltool baseline (kind evaltool.baseline, runs)", path=p)
    if doc.get("schema") != BASELINE_SCHEMA:
        raise DataError(f"baseline schema {doc.get('schema')!r}; this evaltool reads {BASELINE_SCHEMA}", path=p)
    return doc


@dataclass
class GateResult:
    lines: list[str] = field(default_factory=list)
    regressions: int = 0
    missing: int = 0

    @property
    def ok(self) -> bool:
        return self.regressions == 0 and self.missing == 0


def check(baseline_path: str | Path, run_dirs: list[str | Path], n_boot: int = 2000) -> GateResult:
    """Compare each run with its baseline entry; a readable diff, counts of regressions."""
    base = read_baseline(baseline_path)["runs"]
    res = GateResult()
    seen = set()
    for d in run_dirs:
        data = load_run_data(d)
        key = run_key(data.manifest)
        name = ", ".join((data.manifest.get("ablation") or {}).get("rows", [])) or str(d)
        entry = base.get(key)
        if entry is None:
            res.lines.append(f"NEW   {name}: not in the baseline ({key}); not gated")
            continue
        seen.add(key)
        lacking = [e for e in entry["episodes"] if e not in data.rows]
        if lacking:
            raise DataError(f"the run lacks {len(lacking)} of the baseline's {len(entry['episodes'])} episodes "
                            f"(e.g. {lacking[0]}): run the same episodes as the baseline", path=d)
        if entry.get("success_distance") != data.definition["success_distance"]:
            raise DataError(f"scored at success distance {data.definition['success_distance']} m, the baseline at "
                            f"{entry.get('success_distance')} m", path=d)
        rows = {e: data.rows[e] for e in entry["episodes"]}
        now = _metrics_of(rows, n_boot)
        res.lines.append(f"RUN   {name} ({d})" + ("" if entry.get("config_hash") == data.manifest.get("config_hash")
                                                   else "  [resolved config differs from the baseline's: defaults changed?]"))
        flips = [e for e in entry["episodes"] if (entry.get("successes") or {}).get(e) == 1 and row_value(rows[e], "sr") == 0]
        if flips:
            res.lines.append(f"  note {len(flips)} episodes went from success to failure: {', '.join(flips[:10])}")
        for m, b in entry["metrics"].items():
            if m not in now:
                res.regressions += 1
                res.lines.append(f"  FAIL {metric_label(m):10} baseline {fmt_value(m, b['value'])}, now not recorded")
                continue
            _, _, higher = metric_info(m)
            delta = now[m]["value"] - b["value"]
            worse = -delta if higher else delta
            bad = worse > b["tolerance"]
            res.regressions += bad
            res.lines.append(f"  {'FAIL' if bad else 'ok  '} {metric_label(m):10} baseline {fmt_value(m, b['value'])} "
                             f"[{fmt_value(m, b['ci95'][0])}, {fmt_value(m, b['ci95'][1])}]  now {fmt_value(m, now[m]['value'])}  "
                             f"Δ {fmt_value(m, delta, signed=True)}  tolerance {fmt_value(m, b['tolerance'])}")
    for key, entry in base.items():
        if key not in seen:
            res.missing += 1
            res.lines.append(f"GONE  {', '.join(entry.get('rows', []))}: in the baseline but not given ({key})")
    verdict = "PASS" if res.ok else f"FAIL: {res.regressions} metric regressions, {res.missing} baseline runs not given"
    res.lines.append(f"regression gate: {verdict}")
    return res
