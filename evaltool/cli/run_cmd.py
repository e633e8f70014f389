"""``evaltool run``: a closed-loop policy over a benchmark split in the simulator, into a run folder."""

from __future__ import annotations

import argparse
import sys

from evaltool.cli.datasets_cmd import SIZE_HELP


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a policy closed-loop on a benchmark split and write a run folder (manifest, predictions, scores)",
        description="Run a policy in the simulator on every (selected) episode of a benchmark split. "
                    "Settings: defaults < --config FILE.yaml < the flags given here. See docs/runs.md.",
    )
    p.add_argument("--benchmark", help="benchmark name (default gen-r2r; real: r2r-ce, rxr-ce with --scenes-dir)")
    p.add_argument("--split", help="split name (default val_unseen)")
    p.add_argument("--policy", help="reference | sparsenav-oracle | sparsenav (default reference)")
    p.add_argument("--candidates", metavar="SET", help="candidate set: frontier | local | frontier+front | frontier+front+sides")
    p.add_argument("--limit", type=int, metavar="N", help="run only the first N episodes")
    p.add_argument("--episodes", metavar="ID,ID", help="run only these episode ids")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/<benchmark>/<split>/<policy>/<UTC time>)")
    p.add_argument("--overwrite", action="store_true", default=None, help="replace a run already in --out")
    p.add_argument("--resume", action="store_true", help="continue the interrupted run of the same config in --out "
                   "(its finished episodes are kept)")
    p.add_argument("--datasets-root", metavar="DIR", help="built benchmarks (default $EVALTOOL_DATASETS, else "
                   "$XDG_CACHE_HOME/evaltool/datasets; built there when missing)")
    p.add_argument("--manifests", metavar="DIR", dest="manifest_dir", help="benchmark manifests (default: the ones shipped with evaltool)")
    p.add_argument("--size", help=SIZE_HELP)
    p.add_argument("--record", action="store_true", default=None, help="write one episode log per episode (episodes/<id>.mcap)")
    p.add_argument("--seed", type=int, help="run seed (depth noise; default 0)")
    p.add_argument("--scenes-dir", metavar="DIR", help="r2r-ce / rxr-ce: your scans (habitat's scene_datasets or its mp3d/)")
    p.add_argument("--episodes-dir", metavar="DIR", help="r2r-ce / rxr-ce: folder with <split>/<split>.json.gz (default: shared data)")
    p.add_argument("--config", metavar="FILE.yaml", help="run settings (validated; flags override them)")
    p.add_argument("--quiet", action="store_true", help="no per-episode progress lines on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from evaltool.extras import require

    require("sim", "evaltool run")
    from evaltool.reports.score_format import format_result
    from evaltool.reports.standins import stand_in_lines
    from evaltool.runs.config import load_run_config
    from evaltool.runs.runner import run_benchmark

    overrides = {k: getattr(args, k) for k in ("benchmark", "split", "policy", "candidates", "limit", "episodes",
                                               "out", "overwrite", "seed", "scenes_dir", "episodes_dir",
                                               "datasets_root", "manifest_dir", "size")}
    if args.record:
        overrides["record"] = {"enabled": True}
    config = load_run_config(args.config, overrides)
    if config.record.enabled:
        require("logs", "evaltool run --record")

    from tqdm import tqdm

    bar = None
    successes = []

    def progress(rep) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=rep.total, file=sys.stderr, unit="episode", dynamic_ncols=True)
        r = rep.row
        score = "" if r.get("ne") is None else f", NE {r['ne']:.2f} m, SR {r['sr']:.0f}"
        error = f" ({r['error']})" if r["error"] else ""
        bar.write(f"[{rep.index + 1}/{rep.total}] episode {rep.episode_id}: {r['reason']}{score}, {r.get('steps')} steps, "
                  f"{r['seconds']:.1f} s{error}", file=sys.stderr)
        if r.get("sr") is not None:
            successes.append(r["sr"])
        bar.set_postfix(SR=f"{100 * sum(successes) / max(len(successes), 1):.1f}%")
        bar.update(1)

    try:
        result = run_benchmark(config, progress=None if args.quiet else progress, resume=args.resume)
    finally:
        if bar is not None:
            bar.close()
    print(format_result(result.summary, "table"))
    print(f"run folder: {result.out_dir} ({result.completed} completed, {result.failed} failed, {result.seconds:.1f} s)")
    print("\n".join(stand_in_lines([("", result.stand_ins)])))
    for warning in result.warnings:  # the run did not measure what was asked (e.g. every VLM decision a fallback's)
        print(f"evaltool run: warning: {warning}", file=sys.stderr)
    return 1 if result.warnings else 0
