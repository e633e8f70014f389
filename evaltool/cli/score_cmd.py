"""``evaltool score``: VLN-CE metrics of a run, offline, from files."""

from __future__ import annotations

import argparse

_FORMATS = ("table", "json", "csv", "md", "tex")
_PRED_FORMATS = ("auto", "leaderboard", "leaderboard-dedup", "rxr-jsonl")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "score",
        help="score navigation runs offline (SR, SPL, NE, OSR, nDTW, SDTW, CLS)",
        description="Score predictions against VLN-CE episodes and gt files with VLN-CE's metric definitions "
                    "(SPL's d0 from the episode's info.geodesic_distance, nDTW with fastdtw); the default Euclidean "
                    "distance to the goal makes NE/SR/OSR lower/upper bounds of VLN-CE's geodesic ones.",
    )
    p.add_argument("run_dir", nargs="?", metavar="RUN_DIR|LOG.mcap",
                   help="a run folder of episode logs (*.mcap), or one episode log, to score instead of files")
    p.add_argument("--episodes", metavar="FILE", help="VLN-CE episode file (.json or .json.gz)")
    p.add_argument("--gt", metavar="FILE", help="VLN-CE gt file ({episode_id: {locations, actions, forward_steps}})")
    p.add_argument("--predictions", metavar="FILE", action="append", default=[], help="prediction file; repeat to merge several")
    p.add_argument("--prediction-format", choices=_PRED_FORMATS, default="auto", help="prediction file format (default: detect)")
    p.add_argument("--distance", default="euclidean", metavar="SPEC", help="distance to the goal for NE/SR/OSR: euclidean (default; a lower bound of the geodesic "
                   "one) | graph:DIR | geodesic:SCENES_DIR")
    p.add_argument("--dtw", default="fastdtw", metavar="NAME",
                   help="DTW for nDTW/SDTW: fastdtw (default; what VLN-CE's evaluation calls) or exact (Ilharco et al.)")
    p.add_argument("--format", choices=_FORMATS, default="table",
                   help="output format (default table; json and csv have fractions in [0, 1], the others percent)")
    p.add_argument("--per-episode", metavar="OUT.jsonl|OUT.csv",
                   help="also write one row of metrics per episode, in the format the name ends with (.jsonl or .csv)")
    p.add_argument("--by", choices=("scene", "split", "language"),
                   help="also the same table per scene, split or language (RxR-CE), each with its own intervals")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --per-episode file that evaltool did not write")
    p.add_argument("--subset", action="store_true", help="score only the episodes that have predictions")
    p.add_argument("--success-distance", type=float, default=3.0, metavar="M", help="success threshold in metres (default 3.0)")
    p.add_argument("--bootstrap", type=int, default=1000, metavar="N", help="bootstrap resamples for 95%% intervals (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from evaltool.errors import ConfigError
    from evaltool.extras import require
    from evaltool.io.outputs import check_output_file
    from evaltool.reports.score_format import (
        check_per_episode_name,
        format_grouped,
        format_result,
        is_per_episode_rows,
        per_episode_text,
    )
    from evaltool.scoring import ScoreOptions, group_results, score, score_files

    if args.per_episode:  # checked before any work: a named format, never an input, never someone else's file
        kind, _, folder = args.distance.partition(":")  # graph:DIR, geodesic:SCENES_DIR read a folder
        data = folder if kind in ("graph", "geodesic") and folder else None
        check_output_file(args.per_episode, inputs=[args.run_dir, args.episodes, args.gt, *args.predictions, data],
                          overwrite=args.overwrite, what="--per-episode", ours=is_per_episode_rows)
        check_per_episode_name(args.per_episode)
    opts = ScoreOptions(
        distance=args.distance,
        dtw=args.dtw,
        subset=args.subset,
        success_distance=args.success_distance,
        n_boot=args.bootstrap,
        seed=args.seed,
    )
    if args.distance.startswith("geodesic:"):
        require("sim", "evaltool score --distance geodesic:")
    if args.run_dir:
        if args.episodes or args.predictions:
            raise ConfigError("give either RUN_DIR or --episodes/--predictions, not both")
        require("logs", "evaltool score RUN_DIR")
        from evaltool.logs.scoring import load_run_dir

        notes: list[str] = []
        episodes, trajectories = load_run_dir(Path(args.run_dir), notes=notes)
        result = score(episodes, trajectories, opts)
        result.notes.extend(notes)
    else:
        if not args.episodes or not args.predictions:
            raise ConfigError("--episodes and at least one --predictions are required (or a RUN_DIR of episode logs)")
        if not args.gt:
            raise ConfigError("--gt is required: nDTW, SDTW and CLS need the gt locations")
        result = score_files(args.episodes, args.gt, args.predictions, opts, prediction_format=args.prediction_format)
    if args.per_episode:
        out = Path(args.per_episode)
        from evaltool.io.files import write_atomic

        out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(out, per_episode_text(result.per_episode, out))
    if args.by:
        text = format_grouped(result, group_results(result, args.by, n_boot=args.bootstrap, seed=args.seed), args.by, args.format)
    else:
        text = format_result(result, args.format)
    if args.run_dir:
        from evaltool.logs.scoring import perception_summary
        from evaltool.metrics.perception import with_summary

        text = with_summary(text, perception_summary(Path(args.run_dir), n_boot=args.bootstrap, seed=args.seed), args.format)
    print(text)
    return 0
