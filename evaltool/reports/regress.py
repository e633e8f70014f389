"""The regression gate: run folders against a committed baseline, episode by episode.

The quick suite is deterministic, so a baseline (``reports/baseline.json``) holds, per run (keyed by
benchmark, split and the config the table wrote, so it survives default changes elsewhere), every
episode's value of each gated metric. A run regresses when an episode lost a success (SR or OSR
1 -> 0) or an episode's metric is worse than the baseline's by more than that metric's tolerance,
which the baseline file states (:data:`DEFAULT_TOLERANCES` when it is written). Every episode whose
values moved is listed (row, split, episode id, before -> after); improvements pass with a note to
regenerate the baseline. The baseline file is validated before any run is read
(:func:`read_baseline`); writing it is explicit (``--update``) and never replaces a file that is not
a baseline.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.datasets.sizes import split_label
from evaltool.errors import DataError
from evaltool.io.files import write_atomic
from evaltool.io.jsonfiles import loads
from evaltool.io.run_files import RESULTS_VERSION
from evaltool.metrics.registry import METRICS, metric_label
from evaltool.reports.episode_values import episode_value, fmt_value
from evaltool.reports.run_data import load_run_data

BASELINE_KIND = "evaltool.baseline"
BASELINE_SCHEMA = 2
#: metrics the gate checks, per episode, when the runs record them
GATED = ("sr", "spl", "ne", "osr", "ndtw", "trigger_precision", "trigger_recall", "loc_error")
#: per-episode tolerances written into a new baseline (absolute; rates as fractions, distances in m):
#: how much worse one episode's value may be before the gate fails (docs/ablations.md says why)
DEFAULT_TOLERANCES = {"sr": 0.0, "osr": 0.0, "spl": 0.05, "ndtw": 0.05, "ne": 0.5,
                      "trigger_precision": 0.25, "trigger_recall": 0.25, "loc_error": 0.25}
#: a change at most this large (absolute) is float noise: not listed as moved
NOISE = 1e-9
TOLERANCE_TEXT = ("per episode, absolute (rates as fractions, distances in m): an episode fails when it "
                  "lost a success (sr or osr 1 -> 0) or a metric is worse than here by more than its tolerance")
_KEY_SKIP = {"benchmark", "split", "limit", "episodes", "datasets_root", "manifest_dir", "bootstrap", "out", "overwrite"}


def run_key(manifest: dict[str, Any]) -> str:
    """The gate's name for a run: benchmark/split (@size) and the config as written (not defaults)."""
    explicit = (manifest.get("ablation") or {}).get("explicit_config")
    if explicit is None:
        cfg = manifest.get("config") or {}
        explicit = {k: cfg.get(k) for k in ("policy", "policy_config", "candidates", "max_steps", "seed", "depth_noise",
                                            "success_distance") if cfg.get(k) is not None}
    body = json.dumps({k: v for k, v in explicit.items() if k not in _KEY_SKIP}, sort_keys=True, separators=(",", ":"))
    return f"{_split_of(manifest)} {body}"


def _split_of(manifest: dict[str, Any]) -> str:
    """``benchmark/split``, ``@size`` at a size other than the default (another size's episode 7 is
    another episode: never gated against this one's)."""
    ds = manifest.get("dataset") or {}
    return split_label(ds.get("benchmark"), ds.get("split"), ds.get("size"))


def _rows_of(manifest: dict[str, Any], run_dir: str | Path) -> list[str]:
    rows = (manifest.get("ablation") or {}).get("rows")
    return [str(r) for r in rows] if isinstance(rows, list) and rows else [Path(run_dir).name]


def _tables_of(rows: list[str]) -> set[str]:
    """The table ids of ablation rows (``table/row``)."""
    return {r.split("/", 1)[0] for r in rows if "/" in r}


def _id_order(eid: str):
    return (0, int(eid), "") if eid.isdigit() else (1, 0, eid)


def _results_version() -> int:
    return RESULTS_VERSION


def _episode_values(row: dict[str, Any], metrics: list[str]) -> dict[str, float | None]:
    """The episode's values; NaN where a ratio is undefined (0 triggers, no matched entry), ``None``
    where the row does not record the metric."""
    return {m: episode_value(row, m, undefined=math.nan) for m in metrics}


def _stored(v: float | None) -> float | None:
    return None if v is None or math.isnan(v) else v


def baseline_entry(run_dir: str | Path) -> tuple[str, dict[str, Any]]:
    """A run's key and its baseline entry: per episode, the value of every gated metric it records."""
    data = load_run_data(run_dir)
    ids = sorted(data.rows, key=_id_order)
    recorded = [m for m in GATED if any(_stored(episode_value(data.rows[e], m)) is not None for e in ids)]
    if "sr" not in recorded:
        raise DataError("no episode records sr: not a navigation run the gate can check", path=run_dir)
    return run_key(data.manifest), {
        "rows": _rows_of(data.manifest, run_dir),
        "split": _split_of(data.manifest),
        "config_hash": data.manifest.get("config_hash"),
        "success_distance": data.definition["success_distance"],
        "metrics": recorded,
        "episodes": {e: {m: _stored(v) for m, v in _episode_values(data.rows[e], recorded).items()} for e in ids},
    }


def _refuse_to_replace(path: Path, run_dirs: list[str | Path]) -> None:
    """``--update`` writes only a new file or over an evaltool baseline, never inside a run folder."""
    if path.is_dir():
        raise DataError("the baseline path is a folder: give a file name such as reports/baseline.json", path=path)
    target = path.resolve()
    for d in run_dirs:
        root = Path(d).resolve()
        if target == root or root in target.parents:
            raise DataError(f"the baseline would be written inside the run folder {d}: give a path outside every "
                            "run folder (e.g. reports/baseline.json)", path=path)
    if not path.exists():
        return
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        doc = None
    if not isinstance(doc, dict) or doc.get("kind") != BASELINE_KIND:
        raise DataError(f"exists and is not an evaltool baseline (no \"kind\": \"{BASELINE_KIND}\"): --update "
                        "replaces only a baseline; give another path or remove the file", path=path)


def kept_tolerances(path: str | Path) -> dict[str, float] | None:
    """The tolerances of the schema-2 baseline at ``path``, if there is one (``--update`` keeps them)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if isinstance(doc, dict) and doc.get("kind") == BASELINE_KIND and doc.get("schema") == BASELINE_SCHEMA \
            and isinstance(doc.get("tolerances"), dict):
        return doc["tolerances"]
    return None


def write_baseline(path: str | Path, run_dirs: list[str | Path], tolerances: dict[str, float] | None = None
                   ) -> dict[str, Any]:
    """Write the baseline of ``run_dirs`` to ``path`` (atomically), with ``tolerances`` (default: those
    of the baseline it replaces, else :data:`DEFAULT_TOLERANCES`); refuses to replace a file that is
    not a baseline, or to write inside a run folder."""
    p = Path(path)
    _refuse_to_replace(p, run_dirs)
    tolerances = tolerances or kept_tolerances(p)
    runs: dict[str, Any] = {}
    for d in run_dirs:
        key, entry = baseline_entry(d)
        if key in runs:
            raise DataError(f"two run folders have the same config ({key}); give each once", path=d)
        runs[key] = entry
    tables = sorted(set().union(*(_tables_of(e["rows"]) for e in runs.values())))
    doc = {"schema": BASELINE_SCHEMA, "kind": BASELINE_KIND, "results_version": _results_version(),
           "tables": tables, "metrics": list(GATED), "tolerances": dict(tolerances or DEFAULT_TOLERANCES),
           "tolerance": TOLERANCE_TEXT, "runs": dict(sorted(runs.items()))}
    validate_baseline(doc, p)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(p, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    except OSError as exc:
        raise DataError(f"cannot write the baseline ({exc.strerror or exc})", path=p) from None
    return doc


# --- reading and validating ------------------------------------------------------------------------

def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_value(metric: str, v: Any, where: str, p: Path) -> None:
    if v is None:
        if metric == "sr":
            raise DataError(f"{where}.sr = null: every episode needs its success (0 or 1)", path=p)
        return
    if not _is_number(v) or not math.isfinite(v):
        raise DataError(f"{where}.{metric} = {v!r}: expected a finite number or null", path=p)
    rate = METRICS.get(metric).is_rate
    if metric in ("sr", "osr") and v not in (0, 1):
        raise DataError(f"{where}.{metric} = {v!r}: expected 0 or 1 (an episode's success)", path=p)
    if rate and not 0 <= v <= 1:
        raise DataError(f"{where}.{metric} = {v!r}: a rate must be a fraction in [0, 1]", path=p)
    if not rate and v < 0:
        raise DataError(f"{where}.{metric} = {v!r}: expected a distance >= 0 m", path=p)


def validate_baseline(doc: Any, p: Path) -> dict[str, Any]:
    """Refuse a baseline the gate cannot trust, naming the field: kind, schema and results version;
    gated metrics known; a finite tolerance >= 0 for each (rates below 1, so a lost success always
    fails); at least one run, each with episodes, each episode with every metric its run records
    (finite, rates in [0, 1], successes 0 or 1, distances >= 0)."""
    if not isinstance(doc, dict) or doc.get("kind") != BASELINE_KIND:
        raise DataError(f"not an evaltool baseline (expected \"kind\": \"{BASELINE_KIND}\")", path=p)
    if doc.get("schema") != BASELINE_SCHEMA:
        raise DataError(f"baseline schema {doc.get('schema')!r}; this evaltool reads schema {BASELINE_SCHEMA} "
                        "(per-episode values): regenerate it with `make baseline`", path=p)
    if doc.get("results_version") != _results_version():
        raise DataError(f"baseline of results version {doc.get('results_version')!r}; this evaltool's runs are "
                        f"version {_results_version()} (their results changed): regenerate it with `make baseline`", path=p)
    tables = doc.get("tables")
    if not isinstance(tables, list) or not all(isinstance(t, str) for t in tables):
        raise DataError(f"tables = {tables!r}: expected a list of table ids", path=p)
    metrics = doc.get("metrics")
    if not isinstance(metrics, list) or not metrics:
        raise DataError(f"metrics = {metrics!r}: expected a non-empty list of gated metrics", path=p)
    for m in metrics:
        if m not in GATED:
            raise DataError(f"metrics: {m!r} is not a gated metric (valid: {', '.join(GATED)})", path=p)
    if "sr" not in metrics:
        raise DataError("metrics: sr is missing (the gate always checks successes)", path=p)
    tol = doc.get("tolerances")
    if not isinstance(tol, dict):
        raise DataError(f"tolerances = {tol!r}: expected {{metric: tolerance}}", path=p)
    for m in metrics:
        if m not in tol:
            raise DataError(f"tolerances.{m} is missing: every gated metric needs its tolerance", path=p)
        v = tol[m]
        if not _is_number(v) or not math.isfinite(v) or v < 0:
            raise DataError(f"tolerances.{m} = {v!r}: expected a finite number >= 0", path=p)
        if METRICS.get(m).is_rate and v >= 1:
            raise DataError(f"tolerances.{m} = {v!r}: a rate's tolerance must be below 1 (a fraction; a lost "
                            "success must fail)", path=p)
    for m in tol:
        if m not in metrics:
            raise DataError(f"tolerances.{m}: not one of the baseline's metrics ({', '.join(metrics)})", path=p)
    runs = doc.get("runs")
    if not isinstance(runs, dict) or not runs:
        raise DataError(f"runs = {runs!r}: expected at least one run", path=p)
    for key, entry in runs.items():
        where = f"runs[{key.split(' ', 1)[0]}]"
        if not isinstance(entry, dict):
            raise DataError(f"{where}: expected an object", path=p)
        rows = entry.get("rows")
        if not isinstance(rows, list) or not rows or not all(isinstance(r, str) for r in rows):
            raise DataError(f"{where}.rows = {rows!r}: expected a non-empty list of row names", path=p)
        where = f"runs[{key.split(' ', 1)[0]} {', '.join(rows)}]"
        if not isinstance(entry.get("split", ""), str):
            raise DataError(f"{where}.split = {entry['split']!r}: expected benchmark/split text", path=p)
        sd = entry.get("success_distance")
        if sd is not None and (not _is_number(sd) or not math.isfinite(sd) or sd <= 0):
            raise DataError(f"{where}.success_distance = {sd!r}: expected a distance > 0 m", path=p)
        rm = entry.get("metrics")
        if not isinstance(rm, list) or "sr" not in rm or any(m not in metrics for m in rm):
            raise DataError(f"{where}.metrics = {rm!r}: expected the gated metrics it records, sr among them "
                            f"(of {', '.join(metrics)})", path=p)
        eps = entry.get("episodes")
        if not isinstance(eps, dict) or not eps:
            raise DataError(f"{where}.episodes = {eps!r}: expected {{episode id: {{metric: value}}}}, at least one", path=p)
        for eid, vals in eps.items():
            if not isinstance(vals, dict):
                raise DataError(f"{where}.episodes[{eid}] = {vals!r}: expected {{metric: value}}", path=p)
            for m in rm:
                if m not in vals:
                    raise DataError(f"{where}.episodes[{eid}]: {m} is missing (the run records {', '.join(rm)})", path=p)
                _check_value(m, vals[m], f"{where}.episodes[{eid}]", p)
        if not set(_tables_of(rows)) <= set(tables):
            raise DataError(f"{where}: its tables {sorted(_tables_of(rows))} are not among the baseline's tables "
                            f"{tables}", path=p)
    return doc


def read_baseline(path: str | Path) -> dict[str, Any]:
    """The parsed, validated baseline (:func:`validate_baseline`); duplicate keys are an error."""
    p = Path(path)
    if p.is_dir():
        raise DataError("is a folder, expected the baseline file", path=p)
    if not p.is_file():
        raise DataError("no baseline file: write one with `evaltool regress --update --baseline FILE RUN...`", path=p)
    try:
        doc = loads(p.read_text())  # a key given twice is an error here too
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON at line {exc.lineno}: {exc.msg}", path=p) from None
    except UnicodeDecodeError:
        raise DataError("not UTF-8 text: not a baseline file", path=p) from None
    except OSError as exc:
        raise DataError(f"cannot read ({exc.strerror or exc})", path=p) from None
    return validate_baseline(doc, p)


# --- the check -------------------------------------------------------------------------------------

@dataclass
class GateResult:
    lines: list[str] = field(default_factory=list)
    regressions: int = 0  # episodes that regressed
    lost: int = 0  # successes lost
    improved: int = 0  # episodes that improved and did not regress
    missing: int = 0  # baseline runs not given

    @property
    def ok(self) -> bool:
        return self.regressions == 0 and self.missing == 0


def _delta_text(m: str, before: float | None, after: float | None) -> str:
    return f"{metric_label(m)} {fmt_value(m, before)} -> {fmt_value(m, after)}"


def compare_episode(metrics: list[str], tol: dict[str, float], before: dict[str, float | None],
                    after: dict[str, float | None]) -> tuple[list[str], list[str], list[str], bool]:
    """(worse beyond tolerance, worse within it, improved, success lost): texts of one episode's
    changes. ``after`` holds NaN where a ratio became undefined (moved, not failed: the counts behind
    it are gated through the other ratio), ``None`` where the run no longer records the metric (failed)."""
    worse, moved, better = [], [], []
    lost = False
    for m in metrics:
        b, a = before.get(m), after.get(m)
        if b is None and (a is None or math.isnan(a)):
            continue
        text = _delta_text(m, b, None if a is None or math.isnan(a) else a)
        if a is None:
            worse.append(f"{text} (no longer recorded)")
            continue
        if math.isnan(a):
            moved.append(f"{text} (undefined now: its denominator is 0)")
            continue
        if b is None:
            better.append(f"{text} (newly recorded)")
            continue
        delta = a - b
        if abs(delta) <= NOISE:
            continue
        higher = METRICS.get(m).higher_is_better
        worsening = -delta if higher else delta
        if m in ("sr", "osr") and b >= 0.5 > a:
            lost = lost or m == "sr"
            worse.append(f"{text} ({'success' if m == 'sr' else 'oracle success'} lost)")
        elif worsening > tol[m] + NOISE:
            worse.append(f"{text} ({fmt_value(m, delta, signed=True)}, tolerance {fmt_value(m, tol[m])})")
        elif worsening > 0:
            moved.append(f"{text} (within tolerance {fmt_value(m, tol[m])})")
        else:
            better.append(text)
    return worse, moved, better, lost


def _check_given(base: dict[str, Any], runs: list[tuple[str | Path, Any]], baseline_path: str | Path) -> None:
    """Refuse runs of another table set than the baseline's (one line, before any comparison)."""
    given = set().union(*(_tables_of(_rows_of(data.manifest, d)) for d, data in runs)) if runs else set()
    want = set(base["tables"])
    if given != want:
        extra, lacking = sorted(given - want), sorted(want - given)
        what = "; ".join(x for x in (f"runs of tables not in it: {', '.join(extra)}" if extra else "",
                                      f"no run of its tables {', '.join(lacking)}" if lacking else "") if x)
        raise DataError(f"a baseline of another table set (it covers {', '.join(sorted(want)) or 'no table'}; "
                        f"{what}): give the same tables' runs, or regenerate it with `make baseline`", path=baseline_path)


def check(baseline_path: str | Path, run_dirs: list[str | Path]) -> GateResult:
    """Compare each run with its baseline entry, episode by episode; a readable diff and counts."""
    doc = read_baseline(baseline_path)
    base, tol = doc["runs"], doc["tolerances"]
    loaded = [(d, load_run_data(d)) for d in run_dirs]
    _check_given(doc, loaded, baseline_path)
    res = GateResult()
    seen = set()
    for d, data in loaded:
        key = run_key(data.manifest)
        rows = _rows_of(data.manifest, d)
        name = rows[0] + (f" (+{len(rows) - 1} rows)" if len(rows) > 1 else "")
        entry = base.get(key)
        if entry is None:
            res.lines.append(f"NEW    {name}  {_split_of(data.manifest)}: not in the baseline ({key}); not gated")
            continue
        if key in seen:
            raise DataError(f"given twice (config {key})", path=d)
        seen.add(key)
        lacking = [e for e in entry["episodes"] if e not in data.rows]
        if lacking:
            raise DataError(f"the run lacks {len(lacking)} of the baseline's {len(entry['episodes'])} episodes "
                            f"(e.g. {lacking[0]}): run the same episodes as the baseline", path=d)
        if entry.get("success_distance") != data.definition["success_distance"]:
            raise DataError(f"scored at success distance {data.definition['success_distance']} m, the baseline at "
                            f"{entry.get('success_distance')} m", path=d)
        split = entry.get("split") or _split_of(data.manifest)
        changed = "" if entry.get("config_hash") == data.manifest.get("config_hash") else \
            "  [resolved config differs from the baseline's: defaults changed?]"
        res.lines.append(f"RUN    {name}  {split}: {len(entry['episodes'])} episodes ({d}){changed}")
        metrics = entry["metrics"]
        for eid, before in entry["episodes"].items():
            after = _episode_values(data.rows[eid], metrics)
            worse, moved, better, lost = compare_episode(metrics, tol, before, after)
            where = f"{name}  {split}  episode {eid}"
            if worse:
                res.regressions += 1
                res.lost += lost
                res.lines.append(f"  FAIL   {where}: " + "; ".join(worse + moved + better))
            elif better:
                res.improved += 1
                res.lines.append(f"  BETTER {where}: " + "; ".join(better + moved))
            elif moved:
                res.lines.append(f"  MOVED  {where}: " + "; ".join(moved))
        extra = len(set(data.rows) - set(entry["episodes"]))
        if extra:
            res.lines.append(f"  note   {extra} episodes of the run are not in the baseline; not gated")
    for key, entry in base.items():
        if key not in seen:
            res.missing += 1
            res.lines.append(f"GONE   {', '.join(entry['rows'])}: in the baseline but not given ({key})")
    if res.ok:
        verdict = "PASS"
        if res.improved:
            verdict += (f" ({res.improved} episodes improved: regenerate the baseline with `make baseline` to make "
                        "them the reference)")
    else:
        verdict = (f"FAIL: {res.regressions} episodes regressed ({res.lost} successes lost), "
                   f"{res.missing} baseline runs not given")
    res.lines.append(f"regression gate: {verdict}")
    return res
