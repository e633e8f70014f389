"""The power lines under an ablation table (:mod:`evaltool.reports.power` applied to each row's SR
comparison with the default row): Markdown, CSV rows in the table's long format, LaTeX, and the
end-of-session summary line."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from evaltool.reports import power

#: the CSV's power rows: metric name -> what its ``value`` holds
CSV_METRICS = ("sr_discordant_share", "sr_min_detectable_diff", "sr_episodes_to_detect")


@lru_cache(maxsize=4096)
def _row_power(n: int, b: int, c: int) -> power.RowPower:
    return power.row_power(n, b, c)


def table_power(t) -> list[tuple[str, str, power.RowPower]]:
    """(row, split, power) of every non-default row with an SR comparison against the default."""
    out = []
    for r in t.rows:
        if r == t.default:
            continue
        for s, _ in t.splits:
            c = t.cells[(r, s)]
            test = c.tests.get("sr")
            if c.mcnemar is not None and test is not None:
                out.append((r, s, _row_power(test.n, c.mcnemar.b, c.mcnemar.c)))
    return out


def intro(default: str) -> str:
    return (f"SR power against the default ({default}), {power.METHOD}; ψ = the row's share of discordant pairs "
            f"(b + c) / n, {power.DISCORDANT} assumed where there is none yet. The minimum detectable SR difference "
            "is the smallest SR difference (either sign) the test would detect at this episode count; the episode count is the fewest "
            "episodes that would detect the observed ΔSR at that ψ")


def markdown_lines(t) -> list[str]:
    rows = table_power(t)
    if not rows:
        return []
    return ["", f"**Power**: {intro(t.default)}:"] + [f"- {r} ({s}): {p.text()}" for r, s, p in rows]


def csv_rows(t, header: list[str]) -> list[list[Any]]:
    """Three lines per compared row in the table CSV's columns (:data:`CSV_METRICS`: ``value`` is ψ,
    the minimum detectable difference as a fraction, the episode count; empty where there is none);
    ``status`` says whether ψ was observed or assumed, ``test`` the method."""
    out = []
    for r, s, p in table_power(t):
        values = (p.psi, p.mdd, p.n_needed)
        for metric, v in zip(CSV_METRICS, values, strict=True):
            rec = {"row": r, "split": s, "metric": metric, "status": "assumed" if p.assumed else "observed",
                   "episodes": p.n, "value": "" if v is None else repr(v), "test": power.METHOD}
            out.append([rec.get(h, "") for h in header])
    return out


def latex_lines(t, tex) -> list[str]:
    """A footnote-size paragraph under the tabular (``tex`` escapes text)."""
    rows = table_power(t)
    if not rows:
        return []
    def esc(text: str) -> str:
        return tex(text).replace("ψ", r"$\psi$").replace("±", r"$\pm$")

    body = "; ".join(esc(f"{r} ({s}): {p.text()}") for r, s, p in rows)
    return [r"\par\smallskip", r"{\footnotesize " + esc(intro(t.default)) + ". " + body + r".\par}"]


def session_line(table_id: str, rows: list[tuple[str, str, power.RowPower]]) -> str | None:
    """One line for the end of ``evaltool ablate``: the range of the rows' minimum detectable differences."""
    if not rows:
        return None
    mdd = [p.mdd for _, _, p in rows if p.mdd is not None]
    ns = sorted({p.n for _, _, p in rows})
    where = f"n={'/'.join(map(str, ns))}"
    span = (f"±{100 * min(mdd):.1f}" + (f" to ±{100 * max(mdd):.1f}" if max(mdd) > min(mdd) else "") + " points"
            if mdd else "none reachable")
    unreachable = len(rows) - len(mdd)
    need = [p.n_needed for _, _, p in rows if p.n_needed is not None]
    return (f"  {table_id}: minimum detectable SR difference {span} at {where} over {len(rows)} rows"
            + (f" ({unreachable} with none reachable)" if mdd and unreachable else "")
            + (f"; the observed differences would need {min(need):,} to {max(need):,} episodes" if need else ""))
