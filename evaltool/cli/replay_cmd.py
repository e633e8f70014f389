"""``evaltool replay``: re-run the planner over logged episodes with swapped strategies (open loop)."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="re-run the planner over logged episodes with one or more strategies (open loop, no simulator)",
        description="For each episode log and strategy: rebuild M_G from the logged depth and poses, build candidates "
                    "and run the strategy's decision maker at each logged decision, and compare with what the log "
                    "recorded. Numbers are open loop (the path is the logged one). See docs/replay.md.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG_OR_RUN_DIR", help="episode logs (.mcap), run folders or folders of logs")
    p.add_argument("--strategy", action="append", required=True, metavar="FILE.yaml",
                   help="a strategy file (repeat to compare several)")
    p.add_argument("--out", metavar="DIR", help="write replay.json and per_episode.jsonl here")
    p.add_argument("--overwrite", action="store_true", help="replace a replay already in --out")
    p.add_argument("--resume", action="store_true", help="continue the interrupted replay in --out (same strategies, "
                   "options and logs; its finished rows are kept)")
    p.add_argument("--format", choices=("table", "md", "csv", "tex", "json"), default="table", help="output format (default table)")
    p.add_argument("--recover", action="store_true", help="replay truncated or damaged logs up to the damage")
    p.add_argument("--agreement-radius", type=float, default=0.5, metavar="M",
                   help="a replayed target this close (m) to the logged one agrees (default 0.5)")
    p.add_argument("--min-pixels", type=int, default=100, metavar="N",
                   help="pixels for an object to count as visible in the truth (default 100, as visibility.min_pixels)")
    p.add_argument("--scenes-root", metavar="DIR", help="scenes for a privileged decision maker's goal distance (default: the run's manifest)")
    p.add_argument("--preset", help="simulator preset for the map settings (default: the run's manifest, else r2r)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.replay.open_loop import ReplayOptions
    from evaltool.replay.report import format_replay
    from evaltool.replay.run import replay_logs
    from evaltool.replay.strategy import load_strategy
    from evaltool.reports.standins import stand_in_lines

    options = ReplayOptions(agreement_radius=args.agreement_radius, min_pixels=args.min_pixels, recover=args.recover,
                            scenes_root=args.scenes_root, preset=args.preset)
    strategies = [load_strategy(p) for p in args.strategy]
    result = replay_logs(args.logs, strategies, options, out=args.out, overwrite=args.overwrite, resume=args.resume)
    print(format_replay(result, args.format))
    lines = stand_in_lines([(f"strategy {s['label']}", s["stand_ins"]) for s in result.strategies])
    if args.format in ("table", "md"):
        print("\n".join(lines))
    else:  # stdout stays one CSV / LaTeX / JSON document
        print("\n".join(lines), file=sys.stderr)
    for r in result.failed:
        print(f"evaltool replay: error: {r['error']}", file=sys.stderr)
    if result.out_dir is not None:
        print(f"replay folder: {result.out_dir}", file=sys.stderr)
    return 2 if result.failed else 0
