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
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.reports.run_table import format_run_table, load_run

    rows = [load_run(d, label_key=args.label) for d in args.runs]
    metrics = [m.strip() for m in args.metrics.split(",") if m.strip()]
    print(format_run_table(rows, metrics, args.format, title=args.title))
    return 0
