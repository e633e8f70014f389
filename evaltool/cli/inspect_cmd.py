"""``evaltool inspect``: topics, message types, counts and duration of a bag, bag folder or MCAP."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="list the topics, types, counts and duration of a bag or MCAP")
    p.add_argument("file", help="a .bag file, a ROS2 bag folder, a ROS2 .mcap or an episode log")
    p.add_argument("--recover", action="store_true", help="read a truncated MCAP up to the damage")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.extras import require

    require("logs", "evaltool inspect")
    from evaltool.logs.inspect import format_info, inspect_log

    print(format_info(inspect_log(args.file, recover=args.recover)))
    return 0
