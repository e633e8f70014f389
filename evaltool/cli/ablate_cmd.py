"""``evaltool ablate``: every row of the given ablation tables as resumable runs, then the reports."""

from __future__ import annotations

import argparse

from evaltool.cli.args import count_or_all
from evaltool.cli.datasets_cmd import SIZE_HELP

#: episodes per split unless told
EPISODES = 100
_DEFAULT = object()  # --episodes not given (``all`` parses to None)
#: --discordant's default, evaltool.reports.power.DISCORDANT (not imported here: numpy stays unloaded until a command runs)
DISCORDANT = 0.3


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ablate",
        help="run ablation tables (the paper's by name, or table files) as resumable parallel runs and write their reports",
        description="Resolve every row of the tables, run each unique config once (resuming finished episodes), "
                    "then write Markdown/CSV/LaTeX/PNG reports under OUT/tables/. See docs/ablations.md.",
    )
    p.add_argument("tables", nargs="*", metavar="TABLE", help="packaged table names (see --list) or table files (.yaml)")
    p.add_argument("--list", action="store_true", help="list the packaged tables (name, title, file) and exit")
    p.add_argument("--episodes", type=count_or_all, default=_DEFAULT, metavar="N|all",
                   help=f"episodes per split (default {EPISODES}, all with a --size other than default; all = every episode)")
    p.add_argument("--detect", type=float, metavar="DIFF",
                   help="choose the episodes per split that detect this SR difference (a fraction, e.g. 0.04) with "
                        "power 0.8 (exact McNemar, alpha 0.05); capped by the split size; not with --episodes")
    p.add_argument("--discordant", type=float, metavar="SHARE",
                   help=f"the share of episodes where a row and the default differ that --detect assumes (default {DISCORDANT})")
    p.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: the core count)")
    p.add_argument("--executor", choices=("local", "ray"), default="local", help="local process pool (default) or Ray")
    p.add_argument("--address", metavar="HOST:PORT", help="Ray cluster address (default: start a local Ray instance)")
    p.add_argument("--out", metavar="DIR", help="output root (default reports/out; reports/out-SIZE with --size SIZE)")
    p.add_argument("--force", action="store_true", help="start over in run folders that hold another config's run")
    p.add_argument("--overwrite", action="store_true", help="replace report files in --out that evaltool did not write")
    p.add_argument("--datasets-root", metavar="DIR", help="where benchmarks are built (default datasets/build)")
    p.add_argument("--manifest-dir", metavar="DIR", help="where benchmark manifests live (default datasets/)")
    p.add_argument("--no-build", action="store_true", help="do not build missing benchmark splits (error instead)")
    p.add_argument("--size", default="default", help=SIZE_HELP + "; runs at a size never resume another size's")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="N", help="bootstrap resamples of the reports (default 2000)")
    p.add_argument("--no-examples", action="store_true", help="no example BEV renders (they rerun one episode per table)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                   help="policy_config override for every row of every table (repeatable; dotted KEY for nested "
                        "fields, VALUE read as YAML), e.g. --set decision_maker=vlm")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.ablate.overrides import parse_sets
    from evaltool.ablate.runner import AblateOptions, run_ablations
    from evaltool.ablate.suite import packaged_tables
    from evaltool.ablate.summary import format_session
    from evaltool.errors import ConfigError

    if args.list:
        if args.tables:
            raise ConfigError("--list takes no tables")
        tables = packaged_tables()
        width = max(map(len, tables))
        for name, (path, title) in tables.items():
            print(f"{name:<{width}}  {title}  ({path})")
        return 0
    if not args.tables:
        raise ConfigError("give at least one table (a packaged name from --list, or a table file)")
    episodes = (EPISODES if args.size == "default" else None) if args.episodes is _DEFAULT else args.episodes
    if args.detect is not None and args.episodes is not _DEFAULT:
        raise ConfigError("--detect chooses the episodes per split: give --detect or --episodes, not both")
    if args.discordant is not None and args.detect is None:
        raise ConfigError("--discordant is the assumption of --detect: give --detect too")
    discordant = DISCORDANT if args.discordant is None else args.discordant
    out = args.out or ("reports/out" if args.size == "default" else f"reports/out-{args.size}")
    options = AblateOptions(out=out, episodes=episodes, jobs=args.jobs, executor=args.executor, address=args.address,
                            force=args.force, overwrite=args.overwrite, build=not args.no_build,
                            datasets_root=args.datasets_root, manifest_dir=args.manifest_dir, size=args.size,
                            progress=not args.quiet, n_boot=args.bootstrap,
                            examples=not args.no_examples, detect=args.detect, discordant=discordant,
                            base_set=parse_sets(args.sets))
    result = run_ablations(args.tables, options)
    print(format_session(result))
    return 0
