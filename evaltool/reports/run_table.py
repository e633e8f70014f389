"""Comparison tables built only from saved run folders (``summary.json`` + ``manifest.json``).

A run folder's ``summary.json`` is the ``evaltool score --format json`` object. Runs whose metric
definitions differ (DTW variant, distance provider, success distance) are refused, never merged.
Reference values (e.g. the paper's) are shown in their own labelled columns, never as ours.

Intervals are never a point labelled as one: the summary's 95% interval is shown when it was
bootstrapped (``bootstrap.resamples`` >= 1) over at least 2 episodes; otherwise (the ablation
runner writes its summaries with 0 resamples) it is bootstrapped from the folder's
``per_episode.jsonl`` when those rows reproduce the summary's value, and else no interval is shown.
Every format says which.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError, DataError
from evaltool.io.jsonfiles import load_json
from evaltool.io.run_files import PER_EPISODE, read_jsonl
from evaltool.io.yamlfiles import load_yaml
from evaltool.metrics.registry import METRICS, metric_label, scorer_metric
from evaltool.reports.episode_values import row_value
from evaltool.reports.latex import tex_escape
from evaltool.reports.score_format import arrow
from evaltool.reports.standins import StandInLegend
from evaltool.reports.stats import bootstrap_ci
from evaltool.reports.summary_file import read_summary

RESULT_FILE = "summary.json"
MANIFEST_FILE = "manifest.json"
TABLE_FORMATS = ("table", "md", "csv", "tex")


@dataclass(frozen=True)
class RunRow:
    """One row of a comparison table: a saved run's aggregate metrics and its description."""

    name: str
    metrics: dict[str, float | None]
    ci95: dict[str, tuple[float | None, float | None]]
    episodes: int
    definition: dict[str, Any]
    stand_ins: tuple[str, ...] = ()
    reference: dict[str, float] = field(default_factory=dict)
    #: per metric with an interval, where it came from: "summary" or "per_episode"
    ci_source: dict[str, str] = field(default_factory=dict)


def _dotted(obj: Any, key: str) -> Any:
    for part in key.split("."):
        if not isinstance(obj, dict) or part not in obj:
            return None
        obj = obj[part]
    return obj


def load_run(run_dir: str | Path, *, label_key: str | None = None, n_boot: int = 2000) -> RunRow:
    """Read a run folder's summary (and manifest, where present); intervals as the module says
    (``n_boot`` resamples, seed 0, for those bootstrapped from ``per_episode.jsonl``)."""
    d = Path(run_dir)
    path = d / RESULT_FILE
    if not path.is_file():
        raise DataError(f"no {RESULT_FILE}: not a run folder (or the run has not finished)", path=d)
    summary = read_summary(path)
    manifest: dict[str, Any] = {}
    if (d / MANIFEST_FILE).is_file():
        manifest = load_json(d / MANIFEST_FILE)
        if not isinstance(manifest, dict):
            raise DataError("not a run manifest: expected a JSON object", path=d / MANIFEST_FILE)
    name = d.name
    if label_key:
        found = _dotted(manifest, label_key)
        if found is None:
            raise DataError(f"manifest has no field {label_key!r} for the row label", path=d / MANIFEST_FILE)
        name = str(found)
    definition = {
        "dtw": summary.get("dtw"),
        "distance": _distance_kind(summary.get("distance")),
        # the run config's threshold (a run folder); a bare summary says nothing: None
        "success_distance": _dotted(manifest, "config.success_distance"),
        "schema_version": summary.get("schema_version"),
        "dataset": _dotted(manifest, "dataset.cache_key") or _dotted(manifest, "dataset.manifest_hash"),
        "split": None if not manifest else f"{_dotted(manifest, 'dataset.benchmark')}/{_dotted(manifest, 'dataset.split')}",
        "episodes": _episode_set(d),
    }
    ci95, source = _intervals(d, summary, n_boot)
    return RunRow(
        name=name,
        metrics=dict(summary["metrics"]),
        ci95=ci95,
        episodes=int(summary.get("episodes", 0)),
        definition=definition,
        stand_ins=tuple(manifest.get("stand_ins", ())),
        ci_source=source,
    )


def _intervals(d: Path, summary: dict[str, Any], n_boot: int) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
    """Each metric's 95% interval and its source (module docstring); metrics without one are absent."""
    boot = summary.get("bootstrap")
    resamples = boot.get("resamples") if isinstance(boot, dict) else None
    excluded = summary.get("excluded") if isinstance(summary.get("excluded"), dict) else {}
    episodes = int(summary.get("episodes", 0))
    ci95: dict[str, tuple[float, float]] = {}
    source: dict[str, str] = {}
    for k, pair in summary.get("ci95", {}).items():
        n = episodes - (excluded.get(k) if isinstance(excluded.get(k), int) else 0)
        if resamples != 0 and n >= 2 and pair[0] is not None and pair[1] is not None:
            ci95[k], source[k] = (float(pair[0]), float(pair[1])), "summary"
    lacking = [k for k, v in summary["metrics"].items() if k not in ci95 and v is not None]
    if lacking:
        for k, ci in _per_episode_intervals(d, summary["metrics"], lacking, n_boot).items():
            ci95[k], source[k] = ci, "per_episode"
    return ci95, source


def _per_episode_intervals(d: Path, values: dict[str, Any], metrics: list[str], n_boot: int
                           ) -> dict[str, tuple[float, float]]:
    """Bootstrap intervals of ``metrics`` from the folder's per-episode rows, for each metric whose
    rows reproduce the summary's value (mean of the finite per-episode values) and number >= 2."""
    if not (d / PER_EPISODE).is_file():
        return {}
    rows = read_jsonl(d / PER_EPISODE)
    out = {}
    for k in metrics:
        finite = [v for v in (row_value(r, k) for r in rows) if v is not None]
        if len(finite) < 2 or not math.isclose(sum(finite) / len(finite), values[k], rel_tol=1e-9, abs_tol=1e-12):
            continue
        ci = bootstrap_ci(finite, n_boot=n_boot, seed=0)
        if ci is not None:
            out[k] = ci
    return out


def interval_note(rows: Sequence[RunRow], metrics: Sequence[str], n_boot: int) -> str:
    """What the brackets are, run by run: the summary's interval, one bootstrapped here from
    ``per_episode.jsonl``, or none."""
    def names(pred) -> list[str]:
        return [r.name for r in rows if any(pred(r, m) for m in metrics)]

    from_rows = names(lambda r, m: r.ci_source.get(m) == "per_episode")
    none = names(lambda r, m: m not in r.ci_source and r.metrics.get(m) is not None)
    parts = ["95% bootstrap CI in brackets"]
    if from_rows:
        parts.append(f"bootstrapped from per_episode.jsonl ({n_boot} resamples, seed 0; the summary has none) for "
                     + ", ".join(from_rows))
    if none:
        parts.append("no interval (0 resamples or fewer than 2 episodes, and no per-episode rows that reproduce the "
                     "value) for " + ", ".join(none))
    return "; ".join(parts)


def _episode_set(d: Path) -> str | None:
    """The run's episode ids (from per_episode.jsonl) as one comparable string; ``None`` without rows."""
    if not (d / PER_EPISODE).is_file():
        return None
    ids = sorted(str(r["episode_id"]) for r in read_jsonl(d / PER_EPISODE))
    return f"{len(ids)} episodes, sha1 {hashlib.sha1(','.join(ids).encode()).hexdigest()[:10]}"


def _distance_kind(spec: str | None) -> str | None:
    """The distance's kind, not its folder: ``geodesic:/a/b`` and ``geodesic:/c`` define the same metric."""
    if spec is None:
        return None
    return ",".join(part.split(":", 1)[0] for part in spec.split("+"))


def load_reference(path: str | Path) -> tuple[str, dict[str, dict[str, float]]]:
    """Reference values to show beside measured rows: a YAML file ``{source: str, rows: {row label:
    {metric: value}}}`` with rates as fractions and distances in metres (e.g. the paper's table)."""
    p = Path(path)
    data = load_yaml(p, "reference values")
    if not isinstance(data, dict) or not isinstance(data.get("rows"), dict) or not isinstance(data.get("source"), str):
        raise DataError("expected {source: text, rows: {label: {metric: value}}}", path=p)
    rows: dict[str, dict[str, float]] = {}
    for name, values in data["rows"].items():
        if not isinstance(values, dict):
            raise DataError(f"row {name!r}: expected {{metric: value}}", path=p)
        for metric_name, v in values.items():
            scorer_metric(metric_name)
            if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                    or (METRICS.get(metric_name).is_rate and not 0 <= v <= 1)):
                raise DataError(f"row {name!r}, {metric_name}: expected a number (rates as fractions in [0, 1]), found {v!r}", path=p)
        rows[str(name)] = {k: float(v) for k, v in values.items()}
    return data["source"], rows


def attach_reference(rows: Sequence[RunRow], reference: dict[str, dict[str, float]]) -> list[RunRow]:
    """Rows with their reference values (matched by row name)."""
    from dataclasses import replace

    return [replace(r, reference=reference.get(r.name, {})) for r in rows]


def check_comparable(rows: Sequence[RunRow]) -> None:
    """Refuse rows whose metric definitions differ."""
    if not rows:
        raise ConfigError("no runs to compare")
    first = rows[0].definition
    for row in rows[1:]:
        diff = {k: (first.get(k), row.definition.get(k)) for k in first if first.get(k) != row.definition.get(k)}
        if diff:
            what = "; ".join(f"{k}: {a!r} in {rows[0].name} vs {b!r} in {row.name}" for k, (a, b) in diff.items())
            raise ConfigError(f"runs are not comparable (metric definitions differ): {what}")


def _cell(name: str, value: float | None, ci: tuple[float | None, float | None] | None, with_ci: bool) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    scale = 100.0 if METRICS.get(name).is_rate else 1.0
    text = f"{value * scale:.1f}" if scale == 100.0 else f"{value:.2f}"
    if with_ci and ci and ci[0] is not None and ci[1] is not None:
        text += f" [{ci[0] * scale:.1f}, {ci[1] * scale:.1f}]" if scale == 100.0 else f" [{ci[0]:.2f}, {ci[1]:.2f}]"
    return text


def table_rows(rows: Sequence[RunRow], metrics: Sequence[str], *, with_ci: bool = True) -> tuple[list[str], list[list[str]]]:
    refs = sorted({k for r in rows for k in r.reference})
    legend = StandInLegend(r.stand_ins for r in rows)
    head = ["run", "episodes", "stand-ins"] + [f"{metric_label(m)} {arrow(m)}" for m in metrics] + [f"{metric_label(m)} (paper)" for m in refs]
    body = []
    for r in rows:
        cells = [r.name, str(r.episodes), legend.marks(r.stand_ins)]
        cells += [_cell(m, r.metrics.get(m), r.ci95.get(m), with_ci) for m in metrics]
        cells += [_cell(m, r.reference.get(m), None, False) for m in refs]
        body.append(cells)
    return head, body


def format_run_table(
    rows: Sequence[RunRow], metrics: Sequence[str], fmt: str = "md", *, title: str = "", reference_source: str = "",
    n_boot: int = 2000,
) -> str:
    """A comparison table of saved runs: rates in percent with 95% CIs, arrows for direction."""
    for m in metrics:
        scorer_metric(m)  # the run table shows the summaries' metrics, the scorer's
    check_comparable(rows)
    head, body = table_rows(rows, metrics, with_ci=fmt != "csv")
    d = rows[0].definition
    caption = (f"{title + ': ' if title else ''}distance {d['distance']}, dtw {d['dtw']}; rates in %, "
               + interval_note(rows, metrics, n_boot))
    legend = StandInLegend(r.stand_ins for r in rows)
    notes = [caption] + ([f"stand-ins (column stand-ins): {'; '.join(legend.lines())}"] if legend else [])
    if reference_source:
        notes.append(f"(paper) columns: {reference_source}; reported values, not measured here")
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["run", "episodes", *metrics, *[f"{m}_ci95_lo" for m in metrics], *[f"{m}_ci95_hi" for m in metrics],
                    "stand_ins"])
        for r in rows:
            w.writerow([r.name, r.episodes, *[r.metrics.get(m) for m in metrics],
                        *[r.ci95.get(m, (None, None))[0] for m in metrics], *[r.ci95.get(m, (None, None))[1] for m in metrics],
                        "; ".join(r.stand_ins)])
        return buf.getvalue().rstrip("\n")
    if fmt == "tex":
        lines = [r"\begin{tabular}{l" + "r" * (len(head) - 1) + "}", r"\toprule", " & ".join(tex_escape(h) for h in head) + r" \\", r"\midrule"]
        lines += [" & ".join(tex_escape(c) for c in row) + r" \\" for row in body]
        lines += [r"\bottomrule", r"\end{tabular}"] + [f"% {tex_escape(n)}" for n in notes]
        return "\n".join(lines)
    if fmt == "md":
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines + [""] + [f"*{n}*" for n in notes])
    if fmt == "table":
        widths = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(head, widths, strict=True)), "  ".join("-" * w for w in widths)]
        lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in body]
        return "\n".join(lines + notes)
    raise ConfigError(f"unknown table format {fmt!r}; valid: {', '.join(TABLE_FORMATS)}")
