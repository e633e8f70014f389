"""``evaltool score``: VLN-CE metrics of a run, offline, from files."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("score", help="score navigation runs offline (SR, SPL, NE, OSR, nDTW, SDTW, CLS)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.errors import ConfigError

    raise ConfigError("score is not wired yet")
