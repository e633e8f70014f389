"""``score(...)``: VLN-CE metrics of a run, the library function behind ``evaltool score``."""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.results import EpisodeResult, ScoreResult
from evaltool.data.trajectory import Trajectory
from evaltool.errors import ConfigError, DataError
from evaltool.io.predictions import read_predictions
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
from evaltool.metrics.aggregate import aggregate_many
from evaltool.metrics.context import MetricContext
from evaltool.metrics.distance import DistanceProvider, check_distance_name, make_distance
from evaltool.metrics.dtw import DEFAULT_DTW, DTW_MODES
from evaltool.metrics.navigation import actions_unknown
from evaltool.metrics.provenance import DISTANCE_METRICS, d0_note, euclidean_note
from evaltool.metrics.registry import METRICS, scorer_metric

#: the metrics ``evaltool score`` reports, in its output order
DEFAULT_METRICS: tuple[str, ...] = ("sr", "spl", "ne", "osr", "oracle_ne", "ndtw", "sdtw", "cls", "pl", "steps")

#: a prediction whose first position is farther than this from the episode's start belongs elsewhere (m)
START_TOLERANCE = 0.5

#: most bootstrap resamples accepted (more add nothing to a 95% interval and cost memory)
MAX_BOOTSTRAP = 100_000


@dataclass(frozen=True)
class ScoreOptions:
    """Settings of a scoring run.

    Attributes:
        distance: distance provider spec (``euclidean``, ``graph:DIR``, ``geodesic:DIR``) or instance.
        dtw: ``fastdtw`` (the default: what VLN-CE's evaluation calls) or ``exact`` (Ilharco et al.).
        subset: score only the episodes that have predictions (else a missing one is an error).
        metrics: metric names, in output order.
        success_distance: success threshold in metres (strict ``<``).
        n_boot: bootstrap resamples for the 95% intervals.
        seed: bootstrap seed.
    """

    distance: str | DistanceProvider = "euclidean"
    dtw: str = DEFAULT_DTW
    subset: bool = False
    metrics: tuple[str, ...] = DEFAULT_METRICS
    success_distance: float = 3.0
    n_boot: int = 1000
    seed: int = 0

    def __post_init__(self):
        check_score_settings(self.success_distance, self.n_boot, self.seed)
        if isinstance(self.distance, str):
            check_distance_name(self.distance)
        if self.dtw not in DTW_MODES:
            raise ConfigError(f"--dtw {self.dtw!r}: unknown DTW; valid: {', '.join(DTW_MODES)} (default {DEFAULT_DTW}, as VLN-CE)")


def check_score_settings(success_distance: object, n_boot: object, seed: object = 0, *, prefix: str = "--",
                         path: str | Path | None = None) -> None:
    """The scoring settings' ranges: a finite success distance > 0 m, 0 <= bootstrap <= MAX_BOOTSTRAP
    resamples, a seed >= 0 (integers, never booleans); ``prefix`` names them as flags or config keys."""
    sd_name, boot_name = ("--success-distance", "--bootstrap") if prefix == "--" else ("success_distance", "bootstrap")
    if isinstance(success_distance, bool) or not isinstance(success_distance, numbers.Real) or not (
        math.isfinite(success_distance) and success_distance > 0
    ):
        raise ConfigError(f"{sd_name} = {success_distance!r}: expected a finite distance > 0 m", path=path)
    if isinstance(n_boot, bool) or not isinstance(n_boot, numbers.Integral) or not 0 <= n_boot <= MAX_BOOTSTRAP:
        raise ConfigError(f"{boot_name} = {n_boot!r}: expected 0 to {MAX_BOOTSTRAP} resamples (0 = no interval)", path=path)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ConfigError(f"{'--seed' if prefix == '--' else 'seed'} = {seed!r}: expected an integer >= 0", path=path)


def match_predictions(
    episodes: Sequence[Episode], predictions: dict[str, Trajectory], *, key: str = "episode_id", subset: bool = False
) -> tuple[list[Episode], list[Trajectory]]:
    """Pair each episode with its trajectory; unknown keys are an error, missing ones too unless ``subset``."""
    if key == "instruction_id":
        by_key = {e.instruction.instruction_id: e for e in episodes if e.instruction.instruction_id is not None}
        if not by_key:
            raise DataError("predictions are keyed by instruction_id but the episodes carry none (RxR-CE episodes needed)")
    else:
        by_key = {e.episode_id: e for e in episodes}
    unknown = [k for k in predictions if k not in by_key]
    if unknown:
        shown = ", ".join(sorted(unknown)[:5]) + (", ..." if len(unknown) > 5 else "")
        raise DataError(f"predictions for {len(unknown)} unknown {key}s: {shown}")
    if not subset:
        missing = [k for k in by_key if k not in predictions]
        if missing:
            shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
            raise DataError(
                f"no prediction for {len(missing)} of {len(by_key)} episodes ({key}s {shown}); "
                "use --subset to score only the predicted ones"
            )
    eps, trajs = [], []
    for k, ep in by_key.items():
        traj = predictions.get(k)
        if traj is None:
            continue
        if not ep.goals:
            raise DataError("episode has no goal: distance-based metrics need one (give the log a goal, e.g. import --goal)",
                            record=f"episode {ep.episode_id}")
        offset = float(np.linalg.norm(traj.positions[0] - ep.start_position))
        if offset > START_TOLERANCE:
            raise DataError(
                f"prediction starts {offset:.2f} m from the episode's start position (expected the start pose first): "
                "predictions for another split?",
                record=f"episode {ep.episode_id}",
            )
        eps.append(ep)
        trajs.append(traj)
    if not eps:
        raise DataError("no episode has a prediction")
    return eps, trajs


def _aggregate(values: dict[str, np.ndarray], n_boot: int, seed: int) -> tuple[dict, dict, dict]:
    """(means, 95% bootstrap intervals, excluded counts) of per-episode metric columns."""
    metrics, ci95, excluded = {}, {}, {}
    for n, agg in aggregate_many(values, n_boot=n_boot, seed=seed).items():
        metrics[n], ci95[n], excluded[n] = agg.mean, agg.ci95, agg.excluded
    return metrics, ci95, excluded


#: what ``score --by`` groups by, and the per-episode key each reads
GROUP_KEYS = {"scene": "scene_id", "split": "split", "language": "language"}


def grouping_keys(ep: Episode) -> dict[str, str]:
    """The episode's grouping keys that are known (RxR-CE episodes carry a language, R2R-CE none)."""
    keys = {"scene_id": ep.scene_id, "split": ep.split, "language": ep.instruction.language}
    return {k: str(v) for k, v in keys.items() if v is not None}


def group_results(result: ScoreResult, by: str, *, n_boot: int = 1000, seed: int = 0) -> list[tuple[str, ScoreResult]]:
    """The result per value of ``by`` (``scene``, ``split`` or ``language``), each with its own means and
    bootstrap intervals over its episodes, sorted by value; every episode must carry the key."""
    if by not in GROUP_KEYS:
        raise ConfigError(f"--by {by!r}: expected one of {', '.join(GROUP_KEYS)}")
    key = GROUP_KEYS[by]
    missing = [r.episode_id for r in result.per_episode if key not in r.keys]
    if missing:
        hint = " (RxR-CE episodes carry instruction.language; R2R-CE has none)" if by == "language" else ""
        raise DataError(f"--by {by}: {len(missing)} of {len(result.per_episode)} episodes have no {key}{hint}, "
                        f"e.g. episode {missing[0]}")
    groups: dict[str, list] = {}
    for r in result.per_episode:
        groups.setdefault(r.keys[key], []).append(r)
    out = []
    for value in sorted(groups):
        rows = groups[value]
        values = {n: np.array([r.metrics[n] for r in rows], dtype=float) for n in result.metrics}
        metrics, ci95, excluded = _aggregate(values, n_boot, seed)
        out.append((value, dataclasses.replace(result, episodes=len(rows), metrics=metrics, ci95=ci95, excluded=excluded,
                                               per_episode=rows, notes=[])))  # the whole result's notes hold
    return out


def score(
    episodes: Sequence[Episode],
    predictions: dict[str, Trajectory],
    options: ScoreOptions | None = None,
    *,
    key: str = "episode_id",
) -> ScoreResult:
    """Score ``predictions`` (trajectories keyed by ``key``) against ``episodes``."""
    opts = options or ScoreOptions()
    for name in opts.metrics:
        scorer_metric(name)
    provider = make_distance(opts.distance) if isinstance(opts.distance, str) else opts.distance
    eps, trajs = match_predictions(episodes, predictions, key=key, subset=opts.subset)
    ctx = MetricContext(eps, trajs, provider, dtw=opts.dtw, success_distance=opts.success_distance)
    names = [n for n in opts.metrics if not (METRICS.get(n).requires_gt and not ctx.has_gt.any())]
    skipped = [n for n in opts.metrics if n not in names]
    if skipped and tuple(opts.metrics) != DEFAULT_METRICS:  # asked for by name: an error, never a silent drop
        raise ConfigError(f"metrics {', '.join(skipped)} need the gt locations and no episode has them: give the gt file "
                          "(--gt; evaltool.score_files(episodes, gt, ...); or evaltool.io.vlnce.attach_gt before score)")
    # the notes of what the reported metrics stand on: only where a metric reads the distance or d0
    distance_note = euclidean_note(ctx) if any(n in DISTANCE_METRICS for n in names) else None
    notes = [n for n in (distance_note, d0_note(ctx) if {"spl", "d0"} & set(names) else None) if n]
    if skipped:
        notes.append(f"no gt locations: {', '.join(skipped)} not computed")
    no_stop = sum(not t.stop_called for t in trajs)
    if no_stop and {"sr", "spl", "sdtw"} & set(names):
        notes.append(f"{no_stop} of {len(trajs)} episodes ended without STOP: SR, SPL and SDTW count them as failures, "
                     "as VLN-CE does (an imported robot log has no STOP)")
    unknown_steps = sum(actions_unknown(t) for t in trajs)
    if unknown_steps and "steps" in names:
        notes.append(f"steps: {unknown_steps} episodes log poses without actions (imported robot logs): their steps "
                     "are unknown, not the pose count, and left out of the mean")
    if opts.subset and len(eps) < len(episodes):
        notes.append(f"--subset: scored {len(eps)} of {len(episodes)} episodes (those with predictions)")
    values = {n: ctx.value(n) for n in names}
    metrics, ci95, excluded = _aggregate(values, opts.n_boot, opts.seed)
    columns = {n: np.asarray(values[n], dtype=float).tolist() for n in names}  # Python floats, one call per metric
    sources = zip(ctx.distance_sources, ctx.d0_sources, strict=True)
    per_episode = [
        EpisodeResult(ep.episode_id, {n: columns[n][i] for n in names}, {"distance": dist, "d0_source": d0, "dtw": opts.dtw},
                      grouping_keys(ep))
        for i, (ep, (dist, d0)) in enumerate(zip(eps, sources, strict=True))
    ]
    n_logged = int(ctx.logged_distance_mask.sum())
    if n_logged:
        notes.append(f"{n_logged} episodes used simulator-logged distances to goal")
    for n, count in excluded.items():
        if count:
            notes.append(f"{n}: {count} episodes with a non-finite value excluded from the mean")
    return ScoreResult(
        episodes=len(eps),
        distance=ctx.distance_label(),
        dtw=opts.dtw,
        d0=ctx.d0_label(),
        distance_note=distance_note,
        metrics=metrics,
        ci95=ci95,
        excluded=excluded,
        per_episode=per_episode,
        subset=opts.subset,
        notes=notes,
        bootstrap={"resamples": opts.n_boot, "seed": opts.seed, "level": 0.95},
    )


def score_files(
    episodes_path: str | Path,
    gt_path: str | Path | None,
    prediction_paths: Sequence[str | Path],
    options: ScoreOptions | None = None,
    *,
    prediction_format: str = "auto",
) -> ScoreResult:
    """Read a VLN-CE episode file, its gt file and prediction files, then :func:`score` them."""
    named = [("--episodes", episodes_path), ("--gt", gt_path), *(("--predictions", q) for q in prediction_paths)]
    seen: dict[Path, str] = {}
    for flag, q in named:
        if q is None:
            continue
        key = Path(q).resolve()
        if key in seen:
            raise ConfigError(f"{flag} names the same file as {seen[key]}: each input is a different file", path=q)
        seen[key] = flag
    episodes = read_episodes(episodes_path)
    if gt_path is not None:
        episodes = attach_gt(episodes, read_gt(gt_path), gt_path=gt_path, episodes_path=episodes_path)
    preds = read_predictions(prediction_paths, prediction_format)
    result = score(episodes, preds.trajectories, options, key=preds.key)
    formats = sorted(set(preds.formats.values()))
    result.notes.insert(0, f"prediction format: {', '.join(formats)}")
    return result

