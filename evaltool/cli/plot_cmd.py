"""``evaltool plot``: top-down pictures of a run folder's episodes (predicted vs reference path)."""

from __future__ import annotations

import argparse

from evaltool.cli.args import count


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="top-down PNG per episode of a run folder: predicted vs reference path, start, goal, success radius",
        description="One PNG per episode over the scene's navigable map (where the scene loads): the predicted path, "
                    "the reference path, start and heading, goal and success radius. See docs/runs.md#pictures.",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder of evaltool run / ablate")
    p.add_argument("--episodes", metavar="ID,ID", help="only these episode ids (default: every episode of the run)")
    p.add_argument("--limit", type=count, metavar="N", help="at most N pictures")
    p.add_argument("--out", metavar="DIR", help="where the PNGs go (default RUN_DIR/plots)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.extras import require

    require("sim", "evaltool plot")
    require("reports", "evaltool plot")
    from evaltool.runs.plots import plot_run

    episodes = None if args.episodes is None else [e.strip() for e in args.episodes.split(",") if e.strip()]
    written = plot_run(args.run_dir, args.out, episodes=episodes, limit=args.limit)
    for path in written:
        print(path)
    return 0
