"""The end-of-session lines of ``evaltool ablate`` / ``make ablations``: what ran, what is missing, timing."""

from __future__ import annotations

from evaltool.ablate.suite import Missing
from evaltool.reports.stats import sr_half_width


def format_session(result) -> str:
    lines = []
    for t in result.tables:
        cells = result.cells[t.id]
        missing = [c for c in cells if isinstance(c, Missing)]
        lines.append(f"{t.id}: {len(cells) - len(missing)} of {len(cells)} rows run"
                     + (f", MISSING: {', '.join(sorted({c.row for c in missing}))}" if missing else "")
                     + f" -> {result.out / 'tables' / (t.id + '.md')}")
    n_split = sorted({len(st.episodes) for st in result.runs.values()})
    lines.append(f"runs: {len(result.runs)} unique configs; episodes run {result.episodes_run}, resumed {result.episodes_resumed}")
    lines.append(f"wall time {result.seconds:.1f} s, {result.episodes_per_second:.3f} episodes/s "
                 f"({result.jobs} jobs, {result.executor} executor)")
    if n_split:
        n = n_split[0]
        lines.append(f"episodes per split: {', '.join(map(str, n_split))}; SR 95% CI half-width at SR 50%: "
                     f"±{100 * sr_half_width(n):.1f} points (n={n})")
    stale = [st for st in result.runs.values() if st.stale_from]
    if stale:
        lines.append(f"note: {len(stale)} runs resumed rows made at another commit ({stale[0].stale_from[:10]}); "
                     "rerun with --force, or another --out, to measure the current code")
    lines.append(f"reports: {result.out / 'README.md'}")
    return "\n".join(lines)
