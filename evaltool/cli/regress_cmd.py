"""``evaltool regress``: the CI regression gate, run folders against a committed baseline."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "regress",
        help="compare run folders with a baseline, episode by episode; exit 1 on a lost success or a worse metric",
        description="Compares every episode of each run with the baseline's: exit 1 when an episode lost a success "
                    "or a metric is worse by more than the tolerance the baseline file states, 0 otherwise "
                    "(improvements pass, with a note to regenerate the baseline), 2 on bad input (a malformed "
                    "baseline included). --update writes the baseline from the runs instead (only over a baseline).",
    )
    p.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run folders (or @FILE: one run folder per line)")
    p.add_argument("--baseline", required=True, metavar="FILE.json", help="the baseline file (e.g. reports/baseline.json)")
    p.add_argument("--update", action="store_true",
                   help="write the baseline from the given runs (explicit; never automatic; keeps the tolerances of "
                        "the baseline it replaces)")
    p.set_defaults(run=run)


def _run_dirs(items: list[str]) -> list[str]:
    from evaltool.errors import ConfigError

    out = []
    for it in items:
        if it.startswith("@"):
            f = Path(it[1:])
            if not f.is_file():
                raise ConfigError("no such list of run folders", path=f)
            try:
                text = f.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise ConfigError(f"cannot read the list of run folders ({getattr(exc, 'strerror', None) or exc})",
                                  path=f) from None
            listed = [line.strip() for line in text.splitlines() if line.strip()]
            if not listed:
                raise ConfigError("the list of run folders is empty", path=f)
            out += listed
        else:
            out.append(it)
    if not out:
        raise ConfigError("no run folders given")
    return out


def run(args: argparse.Namespace) -> int:
    from evaltool.reports.regress import check, write_baseline

    dirs = _run_dirs(args.runs)
    if args.update:
        doc = write_baseline(args.baseline, dirs)
        n = sum(len(e["episodes"]) for e in doc["runs"].values())
        print(f"baseline written: {args.baseline} ({len(doc['runs'])} runs, {n} episodes; tables "
              f"{', '.join(doc['tables']) or 'none'})")
        return 0
    res = check(args.baseline, dirs)
    print("\n".join(res.lines))
    return 0 if res.ok else 1
