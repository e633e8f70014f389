"""``evaltool regress``: the CI regression gate, run folders against a committed baseline."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "regress",
        help="compare run folders with a baseline (per-metric tolerances from bootstrap CIs); exit 1 on a regression",
        description="Exit 0 when no gated metric is worse than the baseline's by more than its tolerance (the "
                    "half-width of the baseline's 95% bootstrap CI), 1 on a regression, 2 on bad input. "
                    "--update writes the baseline from the runs instead.",
    )
    p.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run folders (or @FILE: one run folder per line)")
    p.add_argument("--baseline", required=True, metavar="FILE.json", help="the baseline file (e.g. reports/baseline.json)")
    p.add_argument("--update", action="store_true", help="write the baseline from the given runs (explicit; never automatic)")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="N", help="bootstrap resamples (default 2000)")
    p.set_defaults(run=run)


def _run_dirs(items: list[str]) -> list[str]:
    from evaltool.errors import ConfigError

    out = []
    for it in items:
        if it.startswith("@"):
            f = Path(it[1:])
            if not f.is_file():
                raise ConfigError("no such list of run folders", path=f)
            out += [line.strip() for line in f.read_text().splitlines() if line.strip()]
        else:
            out.append(it)
    if not out:
        raise ConfigError("no run folders given")
    return out


def run(args: argparse.Namespace) -> int:
    from evaltool.errors import ConfigError
    from evaltool.reports.regress import check, write_baseline

    if not 1 <= args.bootstrap <= 100_000:
        raise ConfigError(f"--bootstrap {args.bootstrap}: expected 1-100000 resamples")
    dirs = _run_dirs(args.runs)
    if args.update:
        doc = write_baseline(args.baseline, dirs, n_boot=args.bootstrap)
        print(f"baseline written: {args.baseline} ({len(doc['runs'])} runs)")
        return 0
    res = check(args.baseline, dirs, n_boot=args.bootstrap)
    print("\n".join(res.lines))
    return 0 if res.ok else 1
