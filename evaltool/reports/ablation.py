"""Ablation tables from run folders' per-episode rows: values with 95% bootstrap CIs, episode counts,
the paper's values in their own column, paired comparisons against the table's default row (the
paired bootstrap interval of the difference; "distinguishable" from a paired test: exact McNemar for
SR/OSR, the Wilcoxon signed-rank test for the other per-episode means, "too few episodes" below the
count at which the test can reject) and a failure breakdown per row.

The runs side by side come from :mod:`evaltool.reports.run_data` (which refuses runs that do not share
their metric definitions); a metric's values from :mod:`evaltool.reports.episode_values`; the formats
(Markdown, CSV, LaTeX) are :mod:`evaltool.reports.ablation_formats`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

from evaltool.metrics.registry import metric_label
from evaltool.reports import stats
from evaltool.reports.episode_values import aggregate, failure_category, is_pooled, row_value
from evaltool.reports.run_data import RunData, check_side_by_side
from evaltool.reports.standins import StandInLegend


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
        if default is not None and not is_pooled(m):  # paired per-episode differences of mean metrics
            a = {k: row_value(r, m) for k, r in default.rows.items()}
            b = {k: row_value(r, m) for k, r in run.rows.items()}
            cell.diff[m] = stats.paired_bootstrap(a, b, n_boot=n_boot, seed=0)
            cell.tests[m] = stats.paired_test(m, a, b)
            if m == "sr":
                cell.mcnemar = stats.mcnemar_exact(a, b)
    cell.failures = Counter(failure_category(r) for r in run.rows.values())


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
