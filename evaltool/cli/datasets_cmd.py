"""``evaltool datasets``: build and list the embedded generated benchmarks."""

from __future__ import annotations

import argparse

_OUT_HELP = "datasets root (default: <manifests>/build with --manifests, else $EVALTOOL_DATASETS, else the user cache)"
SIZE_HELP = ("benchmark size: default, a size the manifest names (shipped: large, >= 1,200 val_unseen episodes over "
             ">= 60 scenes), or SCENESxEPISODES per split, e.g. 40x15 (default: default)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "datasets",
        help="build or list the embedded generated benchmarks",
        description="Benchmark manifests ship with evaltool; builds go to --out, else <manifests>/build for "
                    "--manifests, else $EVALTOOL_DATASETS, else $XDG_CACHE_HOME/evaltool/datasets.",
    )
    p.add_argument("--manifests", default=None, help="folder of benchmark manifests (default: the ones shipped with evaltool)")
    actions = p.add_subparsers(dest="datasets_action", metavar="ACTION", required=True)
    b = actions.add_parser("build", help="generate scenes and VLN-CE splits into the datasets root (cached)")
    b.add_argument("--benchmark", default=None, help="only this benchmark (default: all)")
    b.add_argument("--split", default=None, help="only this split (default: every split marked default)")
    b.add_argument("--size", default="default", help=SIZE_HELP)
    b.add_argument("--force", action="store_true", help="rebuild even when the cache is current")
    b.add_argument("--out", default=None, help=_OUT_HELP)
    b.set_defaults(run=run)
    ls = actions.add_parser("list", help="list benchmarks, their splits and build state")
    ls.add_argument("--size", default=None, help="only this size (default: the default size and every named size)")
    ls.add_argument("--out", default=None, help=_OUT_HELP)
    ls.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.datasets_action == "build":
        from evaltool.datasets.builder import build_datasets
        from evaltool.datasets.sizes import split_label
        from evaltool.extras import require

        require("sim", "evaltool datasets build")

        results = build_datasets(
            benchmark=args.benchmark, split=args.split, force=args.force, manifest_dir=args.manifests, out_root=args.out,
            size=args.size,
        )
        for r in results:
            rep = r.report
            state = f"built in {rep['seconds']:.1f} s" if r.built else "up to date"
            rejected = sum(rep["rejections"].values())
            print(f"{split_label(r.benchmark, r.split, args.size)}: {rep['episodes']} episodes, {rep['scenes']} scenes, "
                  f"{rejected} candidates rejected; {state} -> {r.episodes_path}")
        return 0
    from evaltool.datasets.builder import list_datasets

    for line in list_datasets(manifest_dir=args.manifests, out_root=args.out, size=args.size):
        print(line)
    return 0
