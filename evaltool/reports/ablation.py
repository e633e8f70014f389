"""Ablation tables from run folders' per-episode rows: values with 95% bootstrap CIs, episode counts,
the paper's values in their own column, paired comparisons against the table's default row (the
paired bootstrap interval of the difference; "distinguishable" from a paired test: exact McNemar for
SR/OSR, the Wilcoxon signed-rank test for the other per-episode means, "too few episodes" below the
count at which the test can reject) and a failure breakdown per row.

Runs side by side must share their metric definitions (success distance from the manifest's
``config.success_distance``, DTW variant, distance kind), the dataset (cache key), the split and the
episode set; anything else is refused with the difference named.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import DataError
from evaltool.metrics.perception import RATIOS
from evaltool.reports import stats, table_power
from evaltool.reports.standins import StandInLegend

#: metrics of the per-episode rows that the scorer does not compute (the perception work writes
#: them into the row, or the row's ``stats``): name -> (unit, is_rate, higher_is_better)
ROW_METRICS: dict[str, tuple[str, bool, bool]] = {
    "loc_error": ("m", False, False),
    "trigger_precision": ("", True, True),
    "trigger_recall": ("", True, True),
    **{m: ("per ep.", False, False) for m in ("segmentation_calls", "encoder_passes", "decoder_passes")},
}
#: perception cost per episode (the row's ``perception`` block; the cost model of
#: ``evaltool.metrics.perception.COST_MODEL``): 0 in a row that ran without semantics
COST_METRICS = ("segmentation_calls", "encoder_passes", "decoder_passes")
_LABELS = {"sr": "SR", "spl": "SPL", "ne": "NE", "osr": "OSR", "ndtw": "nDTW", "sdtw": "SDTW", "cls": "CLS",
           "oracle_ne": "oracle NE", "pl": "PL", "steps": "steps", "loc_error": "loc. err",
           "trigger_precision": "trig. P", "trigger_recall": "trig. R", "segmentation_calls": "seg. calls",
           "encoder_passes": "img-enc. passes", "decoder_passes": "prompt-dec. passes"}
#: failure categories, in the order a failed episode is assigned to the first that applies
FAILURES = ("success", "error", "stopped too far", "off the map", "stuck", "landmark never grounded", "step limit")
#: follower outcomes ``stuck`` + ``budget`` at or above this count make a step-limit failure "stuck"
STUCK_OUTCOMES = 10


def metric_info(name: str) -> tuple[str, bool, bool]:
    """(unit, is_rate, higher_is_better) of a metric."""
    if name in ROW_METRICS:
        return ROW_METRICS[name]
    from evaltool.metrics.registry import METRICS

    spec = METRICS.get(name)
    return spec.unit, spec.is_rate, spec.higher_is_better


def metric_label(name: str) -> str:
    return _LABELS.get(name, name)


def row_value(row: dict[str, Any], name: str) -> float | None:
    """A metric of one per-episode row: the row's key, else its ``stats`` or ``perception`` entry."""
    for src in (row, row.get("stats") or {}, row.get("perception") or {}):
        if isinstance(src, dict) and name in src:
            v = src[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return None
            return float(v) if math.isfinite(v) else None
    if name in COST_METRICS and row.get("status", "ok") != "failed" and not isinstance(row.get("perception"), dict):
        return 0.0  # no segmentation ran (semantic scope none)
    return None


#: pooled metrics: name -> (numerator, denominator) from the row's ``perception`` block (the perception
#: work's per-episode counts); the table's value is sum(numerator) / sum(denominator) over episodes
POOLED: dict[str, tuple[Any, str]] = {
    **{m: (num, den) for m, num, den in RATIOS if m in ("trigger_precision", "trigger_recall")},  # the paper's
    "loc_error": (lambda p: p["localization_error_mean"] * p["matched_entries"], "matched_entries"),
}


def _pooled_parts(row: dict[str, Any], name: str) -> tuple[float, float] | None:
    p = row.get("perception")
    if name not in POOLED or not isinstance(p, dict):
        return None
    num, den = POOLED[name]
    try:
        d = float(p[den])
        n = float(num(p) if callable(num) else p[num]) if d > 0 else 0.0
    except (KeyError, TypeError, ValueError):
        return None
    return (n, d) if math.isfinite(n) and math.isfinite(d) else None


def episode_value(row: dict[str, Any], name: str, *, undefined: float | None = None) -> float | None:
    """One episode's value of a metric: for :data:`POOLED` metrics with per-episode counts the
    episode's own ratio (``undefined`` when its denominator is 0), else :func:`row_value` (``None``
    when the row does not record it)."""
    parts = _pooled_parts(row, name)
    if parts is not None:
        return parts[0] / parts[1] if parts[1] > 0 else undefined
    return row_value(row, name)


def aggregate(rows: Sequence[dict[str, Any]], name: str, *, n_boot: int = stats.N_BOOT
              ) -> tuple[float | None, tuple[float, float] | None, int]:
    """(value, 95% CI, episodes counted) of a metric over per-episode rows: the mean of the per-episode
    values, or for :data:`POOLED` metrics with per-episode counts the ratio of their sums (episodes
    resampled for the interval)."""
    parts = [_pooled_parts(r, name) for r in rows]
    if name in POOLED and any(x is not None for x in parts):
        num = np.array([x[0] for x in parts if x is not None])
        den = np.array([x[1] for x in parts if x is not None])
        if den.sum() <= 0:
            return None, None, len(num)
        ci = stats.bootstrap_ratio_ci(num, den, n_boot=n_boot, seed=0)
        return float(num.sum() / den.sum()), ci, len(num)
    finite = [v for v in (row_value(r, name) for r in rows) if v is not None]
    if not finite:
        return None, None, 0
    return sum(finite) / len(finite), stats.bootstrap_ci(finite, n_boot=n_boot, seed=0), len(finite)


def failure_category(row: dict[str, Any]) -> str:
    """The row's category of :data:`FAILURES`."""
    st = row.get("stats") or {}
    if row.get("status") == "failed":
        return "error"
    if row.get("sr") == 1:
        return "success"
    if row.get("reason") == "stop":
        return "stopped too far"
    if st.get("agent-off-map", 0):
        return "off the map"
    if st.get("follower-stuck", 0) + st.get("follower-budget", 0) >= STUCK_OUTCOMES:
        return "stuck"
    per = row.get("perception") if isinstance(row.get("perception"), dict) else {}
    if st.get("final_landmark_grounded") is False or (per.get("queried_landmarks") and per.get("never_localized_share") == 1):
        return "landmark never grounded"
    return "step limit"


@dataclass(frozen=True)
class RunData:
    """A run folder's per-episode rows (by episode id) and what defines its metrics."""

    path: Path
    rows: dict[str, dict[str, Any]]
    definition: dict[str, Any]
    stand_ins: tuple[str, ...]
    manifest: dict[str, Any]


def load_run_data(run_dir: str | Path, episodes: Sequence[str] | None = None) -> RunData:
    """Rows of a run folder (``per_episode.jsonl``), restricted to ``episodes`` when given (all of
    which must be there), with the definition its metrics were computed under."""
    from evaltool.io.run_files import PER_EPISODE, SUMMARY, read_jsonl, require_manifest

    d = Path(run_dir)
    manifest = require_manifest(d)
    if not (d / PER_EPISODE).is_file():
        raise DataError(f"no {PER_EPISODE}: the run has no finished episode", path=d)
    rows = {str(r["episode_id"]): r for r in read_jsonl(d / PER_EPISODE)}
    if episodes is not None:
        lacking = [e for e in episodes if e not in rows]
        if lacking:
            raise DataError(f"{len(lacking)} of the table's episodes are not finished in this run (e.g. {lacking[0]}): "
                            "rerun `evaltool ablate` to resume it", path=d)
        rows = {e: rows[e] for e in episodes}
    summary = {}
    if (d / SUMMARY).is_file():
        from evaltool.io.jsonfiles import load_json

        summary = load_json(d / SUMMARY)
    cfg = manifest.get("config") or {}
    ds = manifest.get("dataset") or {}
    definition = {
        "success_distance": cfg.get("success_distance"),
        "dtw": summary.get("dtw", "exact") if isinstance(summary, dict) else "exact",
        "benchmark": ds.get("benchmark"), "split": ds.get("split"),
        "dataset": ds.get("cache_key") or ds.get("manifest_hash"),
    }
    return RunData(d, rows, definition, tuple(manifest.get("stand_ins") or ()), manifest)


def check_side_by_side(runs: Sequence[tuple[str, RunData]]) -> None:
    """Refuse runs whose metric definitions, dataset, split or episode sets differ."""
    if not runs:
        return
    name0, first = runs[0]
    for name, r in runs[1:]:
        diff = [k for k in first.definition if first.definition[k] != r.definition.get(k)]
        if diff:
            what = "; ".join(f"{k}: {first.definition[k]!r} in {name0} vs {r.definition.get(k)!r} in {name}" for k in diff)
            raise DataError(f"runs cannot share a table ({what})", path=r.path)
        if set(first.rows) != set(r.rows):
            only = sorted(set(first.rows) ^ set(r.rows))
            raise DataError(f"runs cannot share a table: episode sets differ ({len(first.rows)} in {name0} vs {len(r.rows)} "
                            f"in {name}; e.g. episode {only[0]})", path=r.path)


@dataclass
class Cell:
    """One (row, split) of a table."""

    row: str
    split: str
    metrics: tuple[str, ...]
    paper: dict[str, float] = field(default_factory=dict)
    run: RunData | None = None
    missing: str | None = None
    n: int = 0
    values: dict[str, float | None] = field(default_factory=dict)
    ci95: dict[str, tuple[float, float] | None] = field(default_factory=dict)
    diff: dict[str, stats.PairedDiff | None] = field(default_factory=dict)
    tests: dict[str, stats.PairedTest | None] = field(default_factory=dict)
    mcnemar: stats.McNemar | None = None
    failures: Counter = field(default_factory=Counter)
    note: str = ""
    #: why the cell's axis is not measured by its run (the decision maker reads none of the settings
    #: that make it this row): the cell then shows this text, no numbers and no comparison
    unmeasurable: str | None = None

    @property
    def measured(self) -> bool:
        return self.run is not None and self.unmeasurable is None


def fill_cell(cell: Cell, default: RunData | None, *, n_boot: int = stats.N_BOOT) -> None:
    """Values, CIs, failures, and paired comparisons against ``default`` (``None`` for the default row)."""
    run = cell.run
    assert run is not None
    cell.n = len(run.rows)
    if cell.unmeasurable:
        return
    for m in cell.metrics:
        cell.values[m], cell.ci95[m], _ = aggregate(list(run.rows.values()), m, n_boot=n_boot)
        if default is not None and m not in POOLED:  # paired per-episode differences of mean metrics
            a = {k: row_value(r, m) for k, r in default.rows.items()}
            b = {k: row_value(r, m) for k, r in run.rows.items()}
            cell.diff[m] = stats.paired_bootstrap(a, b, n_boot=n_boot, seed=0)
            cell.tests[m] = stats.paired_test(m, a, b)
            if m == "sr":
                cell.mcnemar = stats.mcnemar_exact(a, b)
    cell.failures = Counter(failure_category(r) for r in run.rows.values())


def fmt_value(name: str, value: float | None, *, signed: bool = False) -> str:
    if value is None:
        return "–"
    _, rate, _ = metric_info(name)
    v = value * 100 if rate else value
    return f"{v:+.1f}" if (signed and rate) else f"{v:+.2f}" if signed else f"{v:.1f}" if rate else f"{v:.2f}"


def _ci_text(name: str, ci: tuple[float, float] | None) -> str:
    return "" if ci is None else f"[{fmt_value(name, ci[0])}, {fmt_value(name, ci[1])}]"


@dataclass
class TableReport:
    """A table's cells by split, ready to format."""

    id: str
    title: str
    default: str
    splits: list[tuple[str, tuple[str, ...]]]  # (split key, metrics)
    rows: list[str]
    cells: dict[tuple[str, str], Cell]
    paper_source: str = ""
    notes: list[str] = field(default_factory=list)
    n_boot: int = stats.N_BOOT

    def stand_ins(self) -> list[str]:
        return sorted({s for c in self.cells.values() if c.run for s in c.run.stand_ins})

    def row_stand_ins(self, row: str) -> list[str]:
        """The stand-ins of the row's runs (every split), in their manifest order."""
        out: list[str] = []
        for s, _ in self.splits:
            c = self.cells[(row, s)]
            out += [x for x in (c.run.stand_ins if c.run else ()) if x not in out]
        return out

    def legend(self) -> StandInLegend:
        return StandInLegend(self.row_stand_ins(r) for r in self.rows)

    def row_notes(self) -> list[tuple[str, str]]:
        """(row, note) for every row whose table entry has a ``note:``."""
        return [(r, note) for r in self.rows if (note := next((c.note for s, _ in self.splits
                                                                if (c := self.cells[(r, s)]).note), ""))]

    def unmeasurable(self) -> list[tuple[str, str, str]]:
        """(row, split, reason) of every cell whose axis its run cannot measure."""
        return [(r, s, c.unmeasurable) for r in self.rows for s, _ in self.splits
                if (c := self.cells[(r, s)]).unmeasurable]


#: what the paper ran for its values (its evaluation section: "All experiments, including benchmark
#: evaluation, ablations, and real-robot deployment, use GPT-5 as the VLM"; Val-Unseen splits), by a
#: word of our benchmark's name
PAPER_BENCHMARKS = {"rxr": "RxR-CE", "r2r": "R2R-CE"}
PAPER_VLM = "GPT-5"


def paper_ran(split: str) -> str:
    """What the paper ran for the values beside our ``split`` ("R2R-CE, GPT-5")."""
    bench = split.split("/")[0].lower()
    ran = next((v for k, v in PAPER_BENCHMARKS.items() if k in bench), None)
    return f"{ran + ', ' if ran else ''}{PAPER_VLM}"


def paper_header(split: str, metric: str) -> str:
    """The head of a paper column: the metric and what the paper ran ("SR, paper (R2R-CE, GPT-5)")."""
    return f"{metric_label(metric)}, paper ({paper_ran(split)})"


def build_table(tid: str, title: str, default: str, splits: list[tuple[str, tuple[str, ...]]], rows: list[str],
                cells: dict[tuple[str, str], Cell], *, paper_source: str = "", notes: Sequence[str] = (),
                n_boot: int = stats.N_BOOT) -> TableReport:
    """Check each split's runs can share the table, then fill every cell that has a run."""
    for split, _ in splits:
        present = [(r, cells[(r, split)].run) for r in rows if cells[(r, split)].run is not None]
        check_side_by_side(present)
        base = cells[(default, split)].run
        for r in rows:
            c = cells[(r, split)]
            if c.run is not None:
                fill_cell(c, None if r == default else base, n_boot=n_boot)
    return TableReport(tid, title, default, splits, rows, cells, paper_source, list(notes), n_boot)


# --- formats ----------------------------------------------------------------------------------------

def _columns(t: TableReport) -> list[tuple[str, str]]:
    return [(split, m) for split, ms in t.splits for m in ms]


def paired_text(c: Cell, m: str) -> str:
    """One metric's comparison with the default row: the difference, its paired bootstrap interval
    (none below 2 episodes), the named test, its p and the verdict; "" when nothing was compared."""
    d, test = c.diff.get(m), c.tests.get(m)
    if d is None or test is None:
        return ""
    ci = "" if d.ci95 is None else f" [{fmt_value(m, d.ci95[0], signed=True)}, {fmt_value(m, d.ci95[1], signed=True)}]"
    return f"Δ{metric_label(m)} {fmt_value(m, d.mean, signed=True)}{ci}, {test.text()}"


def _value_text(c: Cell, m: str) -> str:
    if c.run is None:
        return "MISSING"
    if c.unmeasurable:
        return c.unmeasurable
    return f"{fmt_value(m, c.values.get(m))} {_ci_text(m, c.ci95.get(m))}".strip()


def format_markdown(t: TableReport) -> str:
    cols = _columns(t)
    multi = len(t.splits) > 1
    head = ["row", "episodes"] + [f"{(s + ' ') if multi else ''}{metric_label(m)} {'↑' if metric_info(m)[2] else '↓'}"
                                  for s, m in cols]
    head += [f"{(s + ' ') if multi else ''}{paper_header(s, m)}" for s, m in cols]
    head.insert(2, "stand-ins")
    legend = t.legend()
    lines = [f"## {t.title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in t.rows:
        cs = [t.cells[(r, s)] for s, _ in t.splits]
        name = r + (" (default)" if r == t.default else "")
        marks = legend.marks(t.row_stand_ins(r)) if any(c.run for c in cs) else "–"
        if all(c.run is None for c in cs):
            lines.append(f"| {name} | MISSING | {marks} | " + " | ".join(["–"] * len(cols)) + " | "
                         + " | ".join(fmt_value(m, t.cells[(r, s)].paper.get(m)) for s, m in cols) + " |")
            continue
        n = "/".join(str(c.n) if c.run else "MISSING" for c in cs)
        vals = [_value_text(t.cells[(r, s)], m) for s, m in cols]
        paper = [fmt_value(m, t.cells[(r, s)].paper.get(m)) for s, m in cols]
        lines.append("| " + " | ".join([name, n, marks, *vals, *paper]) + " |")
    lines += ["", f"Rates in %, distances in m; 95% bootstrap CI in brackets (episodes resampled, {t.n_boot} draws, "
              "seed 0; none from fewer than 2 episodes)."]
    if legend:
        lines += ["", "**Stand-ins** (column `stand-ins`: what in the row's runs is not the real component):"]
        lines += [f"- {x}" for x in legend.lines()]
    unm = t.unmeasurable()
    if unm:
        lines += ["", "**Not measurable** (the row's run is another row's: its decision maker reads none of the "
                  "settings that make this row; run the table with a maker that reads them, docs/ablations.md):"]
        lines += [f"- {r}{f' ({s})' if multi else ''}: {why}" for r, s, why in unm]
    if t.row_notes():
        lines += ["", "**Row notes:**"] + [f"- {r}: {note}" for r, note in t.row_notes()]
    missing = [(r, s, t.cells[(r, s)].missing) for r in t.rows for s, _ in t.splits if t.cells[(r, s)].missing]
    if missing:
        lines += ["", "**MISSING rows** (a component or field of the shared vocabulary that the code does not have yet):"]
        lines += [f"- {r} ({s}): {why}" for r, s, why in missing]
    tests = [(r, s, [x for x in (paired_text(t.cells[(r, s)], m) for m in ms) if x])
             for r in t.rows for s, ms in t.splits if r != t.default]
    tests = [x for x in tests if x[2]]
    if tests:
        lines += ["", f"**Against the default ({t.default})**, paired over the shared episodes: the difference with "
                  "its paired bootstrap 95% CI, and a paired test at alpha "
                  f"{stats.ALPHA} (exact McNemar for SR and OSR, b = only this row succeeded, c = only the default; "
                  "the Wilcoxon signed-rank test, zero differences dropped, for the other metrics). "
                  "\"distinguishable: yes\" only when the test rejects; \"too few episodes\" below "
                  f"{stats.min_rejectable_n()} episodes, where neither test can reject:"]
        for r, s, txts in tests:
            lines += [f"- {r} ({s}):"] + [f"  - {x}" for x in txts]
    lines += table_power.markdown_lines(t)
    lines += ["", "**Failure breakdown** (per episode, first matching category):", "",
              "| row | split | " + " | ".join(FAILURES) + " |", "|" + "---|" * (len(FAILURES) + 2)]
    for r in t.rows:
        for s, _ in t.splits:
            c = t.cells[(r, s)]
            if c.measured:
                lines.append(f"| {r} | {s} | " + " | ".join(str(c.failures.get(f, 0)) for f in FAILURES) + " |")
    if t.paper_source:
        lines += ["", f"paper columns: {t.paper_source}. Reported by the paper, not measured here; never a target."]
    lines += [f"- {n}" for n in t.notes]
    return "\n".join(lines) + "\n"


def csv_rows(t: TableReport) -> list[list[Any]]:
    """The CSV's rows (header first): one line per (row, split, metric), numbers as plain floats."""
    out: list[list[Any]] = [["row", "split", "metric", "status", "episodes", "value", "ci95_lo", "ci95_hi", "paper",
                             "diff_vs_default", "diff_ci95_lo", "diff_ci95_hi", "mcnemar_p", "missing_reason",
                             "test", "p_value", "distinguishable", "stand_ins", "stand_ins_text", "not_measurable",
                             "paper_ran", "row_note"]]
    legend = t.legend()
    for r in t.rows:
        si = t.row_stand_ins(r)
        for s, ms in t.splits:
            c = t.cells[(r, s)]
            status = ("missing" if c.run is None else "not measurable" if c.unmeasurable
                      else "default" if r == t.default else "ok")
            for m in ms:
                d = c.diff.get(m)
                dci = d.ci95 if d else None
                test = c.tests.get(m)
                ci = c.ci95.get(m)
                out.append([r, s, m, status,
                            c.n if c.run else "", _num(c.values.get(m)), _num(ci[0] if ci else None),
                            _num(ci[1] if ci else None), _num(c.paper.get(m)), _num(d.mean if d else None),
                            _num(dci[0] if dci else None), _num(dci[1] if dci else None),
                            _num(c.mcnemar.p if (m == "sr" and c.mcnemar) else None), c.missing or "",
                            test.name if test else "", _num(test.p if test else None), test.verdict if test else "",
                            legend.marks(si) if c.run else "", "; ".join(si), c.unmeasurable or "",
                            paper_ran(s), c.note])
    return out


def _num(v: float | None) -> str:
    return "" if v is None else repr(float(v))


def format_csv(t: TableReport) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    rows = csv_rows(t)
    w.writerows(rows + table_power.csv_rows(t, rows[0]))
    return buf.getvalue()


def format_failures_csv(t: TableReport) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["row", "split", "episodes", *FAILURES])
    for r in t.rows:
        for s, _ in t.splits:
            c = t.cells[(r, s)]
            if c.measured:
                w.writerow([r, s, c.n, *[c.failures.get(f, 0) for f in FAILURES]])
    return buf.getvalue()


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
        "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "↑": r"$\uparrow$", "↓": r"$\downarrow$", "–": "--",
        "Δ": r"$\Delta$"}


def tex(s: str) -> str:
    """Any text as LaTeX (every special character escaped)."""
    return "".join(_TEX.get(ch, ch) for ch in s)


def format_latex(t: TableReport) -> str:
    """A booktabs table laid out like the paper's: one column per metric (grouped by split), our
    value with its CI, then the paper's value in its own column."""
    cols = _columns(t)
    multi = len(t.splits) > 1
    spec = "l" + "r" + "l" + "rr" * len(cols)
    legend = t.legend()
    lines = [r"\begin{table}[t]", r"\centering", r"\begin{tabular}{" + spec + "}", r"\toprule"]
    if multi:
        groups = " & ".join(rf"\multicolumn{{{2 * len(ms)}}}{{c}}{{{tex(s)}}}" for s, ms in t.splits)
        lines.append(r" & & & " + groups + r" \\")
        start = 4
        rules = []
        for _, ms in t.splits:
            rules.append(rf"\cmidrule(lr){{{start}-{start + 2 * len(ms) - 1}}}")
            start += 2 * len(ms)
        lines.append(" ".join(rules))
    head = ["Row", "$n$", "Stand-ins"]
    for s, m in cols:
        arrow = r"$\uparrow$" if metric_info(m)[2] else r"$\downarrow$"
        head += [f"{tex(metric_label(m))} {arrow}", tex(paper_header(s, m))]
    lines += [" & ".join(head) + r" \\", r"\midrule"]
    for r in t.rows:
        cs = [t.cells[(r, s)] for s, _ in t.splits]
        n = "/".join(str(c.n) if c.run else "--" for c in cs)
        cells = [tex(r) + (" (default)" if r == t.default else ""), n,
                 tex(legend.marks(t.row_stand_ins(r))) if any(c.run for c in cs) else "--"]
        for s, m in cols:
            c = t.cells[(r, s)]
            if c.run is None:
                cells.append(r"\textit{missing}")
            elif c.unmeasurable:
                cells.append(r"\textit{" + tex(c.unmeasurable) + "}")
            else:
                ci = c.ci95.get(m)
                cells.append(tex(fmt_value(m, c.values.get(m))) + (rf" {{\scriptsize [{tex(fmt_value(m, ci[0]))}, "
                                                                 rf"{tex(fmt_value(m, ci[1]))}]}}" if ci else ""))
            cells.append(tex(fmt_value(m, c.paper.get(m))))
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    lines += table_power.latex_lines(t, tex)
    cap = f"{tex(t.title)}. Rates in \\%, distances in m; 95\\% bootstrap CIs in brackets; (paper): reported by the paper, not measured here."
    missing = sorted({r for r in t.rows for s, _ in t.splits if t.cells[(r, s)].missing})
    if missing:
        cap += " Missing rows (component not implemented yet): " + ", ".join(tex(m) for m in missing) + "."
    if legend:
        cap += " Stand-ins per row: " + tex("; ".join(legend.lines())) + "."
    unm = sorted({why for _, _, why in t.unmeasurable()})
    if unm:
        cap += " Rows marked " + tex("; ".join(unm)) + ": their run is another row's, equal by construction."
    if t.row_notes():
        cap += " Row notes: " + tex("; ".join(f"{r}: {note}" for r, note in t.row_notes())) + "."
    lines += [r"\caption{" + cap + "}", rf"\label{{tab:{''.join(ch if ch.isalnum() else '-' for ch in t.id)}}}", r"\end{table}"]
    return "\n".join(lines) + "\n"
