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


def scaling_line(jobs1_out: str, jobs2_out: str) -> str:
    """``--jobs 2`` vs ``--jobs 1`` episodes/s from two sessions' ``ablate.json`` (same work, fresh folders)."""
    import json
    from pathlib import Path

    t1, t2 = (json.loads((Path(d) / "ablate.json").read_text())["timing"] for d in (jobs1_out, jobs2_out))
    r1, r2 = t1["episodes_per_second"], t2["episodes_per_second"]
    return (f"scaling: --jobs 1 {r1:.3f} episodes/s, --jobs {t2['jobs']} {r2:.3f} episodes/s, ratio "
            f"{r2 / r1 if r1 else float('nan'):.2f}x ({t1['episodes_run']} episodes each, worker start-up included)")
