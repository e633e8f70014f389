"""The formats of an ablation table (:class:`~evaltool.reports.ablation.TableReport`): Markdown, the
CSV of its cells (and of its failure breakdown), and a booktabs LaTeX table laid out like the paper's."""

from __future__ import annotations

import csv
import io
from typing import Any

from evaltool.metrics.registry import METRICS, metric_label
from evaltool.reports import stats, table_power
from evaltool.reports.ablation import Cell, TableReport, paper_header, paper_ran
from evaltool.reports.episode_values import FAILURES, fmt_value
from evaltool.reports.latex import tex_escape as tex


def _ci_text(name: str, ci: tuple[float, float] | None) -> str:
    return "" if ci is None else f"[{fmt_value(name, ci[0])}, {fmt_value(name, ci[1])}]"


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
    head = ["row", "episodes"] + [f"{(s + ' ') if multi else ''}{metric_label(m)} {'↑' if METRICS.get(m).higher_is_better else '↓'}"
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
        lines += ["", "**MISSING rows** (a registered component that cannot be built here, and why):"]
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
        arrow = r"$\uparrow$" if METRICS.get(m).higher_is_better else r"$\downarrow$"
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
        cap += " Missing rows (component not buildable here): " + ", ".join(tex(m) for m in missing) + "."
    if legend:
        cap += " Stand-ins per row: " + tex("; ".join(legend.lines())) + "."
    unm = sorted({why for _, _, why in t.unmeasurable()})
    if unm:
        cap += " Rows marked " + tex("; ".join(unm)) + ": their run is another row's, equal by construction."
    if t.row_notes():
        cap += " Row notes: " + tex("; ".join(f"{r}: {note}" for r, note in t.row_notes())) + "."
    lines += [r"\caption{" + cap + "}", rf"\label{{tab:{''.join(ch if ch.isalnum() else '-' for ch in t.id)}}}", r"\end{table}"]
    return "\n".join(lines) + "\n"
