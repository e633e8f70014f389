"""The end-of-session lines of ``evaltool ablate`` / ``make ablations``: what ran, what is missing, timing."""

from __future__ import annotations

from evaltool.ablate.suite import Missing
from evaltool.errors import ConfigError, EvaltoolError
from evaltool.io.jsonfiles import loads
from evaltool.io.run_files import PER_EPISODE, read_jsonl
from evaltool.reports import power
from evaltool.reports.standins import StandInLegend
from evaltool.reports.stats import sr_half_width
from evaltool.reports.table_power import session_line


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
    lines += ray_lines(getattr(result, "executor_report", {}))
    frames = result.frames_cast + result.frames_cached
    if frames:
        lines.append(f"sparse frames: {frames}, {result.frames_cached} ({100 * result.frames_cached / frames:.1f} %) "
                     "from the frame cache (another row's frame of the same pose)")
    if n_split:
        n = n_split[0]
        lines.append(f"episodes per split: {', '.join(map(str, n_split))}; SR 95% CI half-width at SR 50%: "
                     f"±{100 * sr_half_width(n):.1f} points (n={n})")
        lines += power_lines(result)
    stale = [st for st in result.runs.values() if st.stale_from]
    if stale:
        lines.append(f"note: {len(stale)} runs resumed rows made at another commit ({stale[0].stale_from[:10]}); "
                     "rerun with --force, or another --out, to measure the current code")
    lines += stand_in_summary(result)
    lines.append(f"reports: {result.out / 'README.md'}")
    return "\n".join(lines)


def ray_lines(report: dict) -> list[str]:
    """A Ray session's nodes (units and episodes each), the nodes that died and the units run again."""
    if report.get("executor") != "ray":
        return []
    ran = [(node, n) for node, n in report["nodes"].items() if n["units"]]
    lines = [f"ray: {len(ran)} of {len(report['nodes'])} nodes ran units: "
             + "; ".join(f"{node[:8]} {n['units']} units, {n['episodes']} episodes" for node, n in ran)]
    if report["retries"]:
        dead = ", ".join(node[:8] for node in report["dead_nodes"]) or "none"
        lines.append(f"ray: {len(report['retries'])} units lost with their node or worker and run again (dead nodes: {dead}); "
                     "each episode's row is written once, when its unit ends")
    return lines


def stand_in_summary(result) -> list[str]:
    """Every stand-in of the session once (a marker each), then per table each row's markers."""
    per_cell = {}  # (table, row) -> stand-ins of its runs (every split)
    for t in result.tables:
        for c in result.cells[t.id]:
            key = result.cell_runs.get((t.id, c.row, c.split.key))
            if key is not None:
                per_cell.setdefault((t.id, c.row), []).extend(
                    s for s in result.runs[key].policy.stand_ins if s not in per_cell.get((t.id, c.row), []))
    legend = StandInLegend(per_cell.values())
    if not per_cell:
        return []
    lines = ["stand-ins of this session:" if legend else "stand-ins of this session: none"]
    lines += [f"  {x}" for x in legend.lines()]
    for t in result.tables:
        rows = [(r.name, per_cell[(t.id, r.name)]) for r in t.rows if (t.id, r.name) in per_cell]
        if rows and legend:
            lines.append(f"  {t.id}: " + "; ".join(f"{name} {legend.marks(si)}" for name, si in rows))
    return lines


def power_lines(result) -> list[str]:
    """The SR power of every table's rows (their range), and what ``--detect`` chose."""
    lines = [x for x in (session_line(tid, rows) for tid, rows in result.power.items()) if x]
    if lines:
        lines.insert(0, f"SR power against each table's default ({power.METHOD}):")
    if result.detect is not None:
        lines.append(detect_text(result))
    return lines


def detect_text(result) -> str:
    """What ``--detect`` chose: the episode count for the target, and each split that caps it."""
    target, psi, n = result.detect
    asked = (f"{n:,} episodes per split" if n is not None
             else f"more than {power.MAX_EPISODES:,} episodes per split (every episode run)")
    text = (f"--detect {target:g} (discordant share {psi:g} assumed, --discordant): {asked} detect an SR difference of "
            f"{100 * target:.1f} points with power {power.POWER}")
    sizes = {f"{st.spec.config.benchmark}/{st.spec.config.split}": len(st.all_eps) for st in result.runs.values()}
    capped = {k: m for k, m in sorted(sizes.items()) if n is None or m < n}
    if capped:
        text += "; capped by the split size: " + ", ".join(
            f"{k} has {m} episodes (minimum detectable there: {_mdd_text(m, psi)})" for k, m in capped.items())
    return text


def _mdd_text(n: int, psi: float) -> str:
    mdd = power.min_detectable(n, psi)
    return "none reachable" if mdd is None else f"±{100 * mdd:.1f} points"


#: the settings :func:`scaling_report` compares, as ``make ablations-scaling`` names their folders
SCALING_SETTINGS = (("", "defaults: --jobs 1 casts on every core, a worker on its share"),
                    ("-t1", "one ray-casting thread in every process"))


def _episode_seconds(session) -> float:
    """The summed ``seconds`` of a session's per-episode rows (every run folder under ``runs/``)."""
    total, files = 0.0, sorted(session.glob(f"runs/*/*/{PER_EPISODE}"))
    if not files:
        raise ConfigError(f"{session}: no {PER_EPISODE} under runs/; run make ablations-scaling")
    for path in files:
        for n, row in enumerate(read_jsonl(path), start=1):
            try:
                total += float(row["seconds"])
            except (ValueError, KeyError, TypeError) as e:
                raise ConfigError(f"{path}: row {n} has no episode seconds ({e.__class__.__name__})") from None
    return total


def scaling_report(root: str, rounds: int) -> str:
    """``--jobs 2`` vs ``--jobs 1`` episodes/s from ``make ablations-scaling``'s sessions under ``root``
    (``jobs{1,2}{setting}-{round}/ablate.json``, the same fresh work each, run alternately).

    Per setting: each round's ratio and the ratio of the best rates. A shared machine only slows a
    run down, so each side's best round is the nearest to what it can do (as ``timeit`` takes the
    minimum); the rounds show the spread. Then the same rounds by the episodes' own seconds (summed
    over the rows; a pool's workers summed): ``jobs`` times the one-job sum over the pool's is what
    the pool would reach with no start-up and no tail, and the measured ratio's share of it is the
    pool's efficiency. Under the defaults that bound is below 2x: one job casts rays on every core.
    """
    from pathlib import Path

    def timing(name: str) -> dict:
        path = Path(root) / name / "ablate.json"
        try:
            return loads(path.read_text())["timing"]
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError(f"{path}: no session timing ({e.__class__.__name__}); run make ablations-scaling") from None

    if not isinstance(rounds, int) or rounds < 1:
        raise ConfigError(f"scaling rounds = {rounds!r}: expected a positive integer")
    lines = []
    for suffix, label in SCALING_SETTINGS:
        names = [(f"jobs1{suffix}-{r}", f"jobs2{suffix}-{r}") for r in range(1, rounds + 1)]
        t1 = [timing(a) for a, _ in names]
        t2 = [timing(b) for _, b in names]
        r1 = [t["episodes_per_second"] for t in t1]
        r2 = [t["episodes_per_second"] for t in t2]
        ratios = [b / a if a else float("nan") for a, b in zip(r1, r2, strict=True)]
        best = max(r2) / max(r1) if max(r1) else float("nan")
        jobs = t2[0]["jobs"]
        lines.append(f"scaling [{label}]: --jobs 1 best {max(r1):.3f} episodes/s, --jobs {jobs} best "
                     f"{max(r2):.3f} episodes/s, ratio {best:.2f}x; per round {_join(ratios, '{:.2f}x')} "
                     f"({len(r1)} rounds alternated, {t1[0]['episodes_run']} episodes each, worker start-up included)")
        s1 = [_episode_seconds(Path(root) / a) for a, _ in names]
        s2 = [_episode_seconds(Path(root) / b) for _, b in names]
        bound = [jobs * a / b if b else float("nan") for a, b in zip(s1, s2, strict=True)]
        share = [r / c if c else float("nan") for r, c in zip(ratios, bound, strict=True)]
        lines.append(f"  episode seconds: --jobs 1 {_join(s1, '{:.1f}')} s, --jobs {jobs} {_join(s2, '{:.1f}')} s "
                     f"(its workers summed): with no start-up and no tail at most {_join(bound, '{:.2f}x')}; "
                     f"the pool reached {_join([100 * x for x in share], '{:.0f} %')} of that")
        c1, c2 = [_cached_share(t) for t in t1], [_cached_share(t) for t in t2]
        if None not in c1 + c2:
            lines.append(f"  sparse frames from the frame cache: --jobs 1 {_join(c1, '{:.1f} %')}, --jobs {jobs} "
                         f"{_join(c2, '{:.1f} %')}")
    return "\n".join(lines)


def _cached_share(timing: dict) -> float | None:
    """The percentage of a session's sparse frames its workers' frame caches gave (``None``: not recorded)."""
    frames = timing.get("sparse_frames")
    if not isinstance(frames, dict):
        return None
    try:
        cast, cached = int(frames["cast"]), int(frames["from_cache"])
    except (KeyError, TypeError, ValueError):
        return None
    return 100.0 * cached / (cast + cached) if cast + cached else 0.0


def _join(values, fmt: str) -> str:
    return ", ".join(fmt.format(v) for v in values)


def _main(argv: list[str]) -> int:
    """``python -m evaltool.ablate.summary ROOT ROUNDS``: :func:`scaling_report` (for the Makefile)."""
    import sys

    try:
        if len(argv) != 2 or not argv[1].strip().isdigit():
            raise ConfigError(f"usage: python -m evaltool.ablate.summary ROOT ROUNDS (a positive integer), got {argv}")
        print(scaling_report(argv[0], int(argv[1])))
    except EvaltoolError as e:  # a bad session file (DataError) too: one line
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(_main(sys.argv[1:]))
