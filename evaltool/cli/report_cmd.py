"""``evaltool report``: a comparison table of saved run folders."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="compare saved run folders in one table (Markdown, CSV, LaTeX, terminal)",
        description="Build a table from run folders' summary.json; runs with different metric definitions are refused.",
    )
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders (each with summary.json)")
    p.add_argument("--metrics", default="sr,spl,ne,osr,ndtw", help="comma-separated metric names (default sr,spl,ne,osr,ndtw)")
    p.add_argument("--format", choices=("table", "md", "csv", "tex"), default="table", help="output format (default table)")
    p.add_argument("--label", metavar="FIELD", help="manifest field (dotted path) naming each row; default: the folder name")
    p.add_argument("--title", default="", help="caption prefix")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="N",
                   help="resamples for intervals bootstrapped from a run's per_episode.jsonl, where its summary has "
                        "none (default 2000, seed 0)")
    p.add_argument("--reference", metavar="FILE.yaml", help="reference values to show beside the rows, e.g. the paper's ({source, rows})")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.errors import ConfigError
    from evaltool.reports.run_table import attach_reference, format_run_table, load_reference, load_run

    if not 1 <= args.bootstrap <= 100_000:
        raise ConfigError(f"--bootstrap {args.bootstrap}: expected 1 to 100000 resamples")
    rows = [load_run(d, label_key=args.label, n_boot=args.bootstrap) for d in args.runs]
    source = ""
    if args.reference:
        source, ref = load_reference(args.reference)
        rows = attach_reference(rows, ref)
    metrics = [m.strip() for m in args.metrics.split(",") if m.strip()]
    print(format_run_table(rows, metrics, args.format, title=args.title, reference_source=source, n_boot=args.bootstrap))
    return 0
