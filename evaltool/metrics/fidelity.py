"""Path-fidelity metrics against the gt file's dense locations: nDTW, SDTW (Ilharco et al. 2019) and
CLS (Jain et al. 2019). Point cost is 3-D Euclidean; the threshold is the success distance (3 m)."""

from __future__ import annotations

import numpy as np

from evaltool.metrics.context import MetricContext
from evaltool.metrics.dtw import dtw_many, normalized_dtw, pairwise_euclidean
from evaltool.metrics.navigation import polyline_lengths
from evaltool.metrics.registry import metric


def _with_gt(ctx: MetricContext) -> np.ndarray:
    return np.flatnonzero(ctx.has_gt)


@metric("dtw", label="DTW", unit="m", higher_is_better=False, requires_gt=True, description="DTW(P, R) of the de-duplicated path P to the gt locations R")
def dtw_distance(ctx: MetricContext) -> np.ndarray:
    if ctx.dtw == "exact":
        return ctx.path_reference[0]
    out = np.full(len(ctx), np.nan)
    idx = _with_gt(ctx)
    if len(idx):
        out[idx] = dtw_many([ctx.unique_paths[i] for i in idx], [ctx.episodes[i].gt_locations for i in idx], ctx.dtw)
    return out


@metric("ndtw", label="nDTW", unit="fraction", higher_is_better=True, needs=("dtw",), requires_gt=True, description="normalized DTW exp(-DTW / (|R| 3 m))")
def ndtw(ctx: MetricContext) -> np.ndarray:
    ref_len = np.array([len(e.gt_locations) if e.gt_locations is not None else np.nan for e in ctx.episodes], dtype=float)
    return normalized_dtw(ctx.value("dtw"), ref_len, ctx.success_distance)


@metric("sdtw", label="SDTW", unit="fraction", higher_is_better=True, needs=("sr", "ndtw"), requires_gt=True, description="success weighted by nDTW")
def sdtw(ctx: MetricContext) -> np.ndarray:
    sr = ctx.value("sr")
    out = sr * ctx.value("ndtw")
    out[(sr == 0) & ctx.has_gt] = 0.0  # a failure scores 0 (habitat), also where nDTW is not finite
    return out


def coverage_weighted_length_score(path: np.ndarray, ref: np.ndarray, threshold: float, nearest: np.ndarray | None = None) -> float:
    """CLS(P, R) = PC(P, R) * LS(P, R), Jain et al. (2019).

    PC = mean over r in R of exp(-d(r, P) / threshold); EPL = PC * PL(R);
    LS = EPL / (EPL + |EPL - PL(P)|) (1 when both are 0). ``nearest``: d(r, P) for each r, if known.
    """
    if nearest is None:
        nearest = pairwise_euclidean(ref, path).min(axis=1)
    pc = float(np.exp(-nearest / threshold).mean())
    pl_ref = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum())
    pl_path = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    epl = pc * pl_ref
    denom = epl + abs(epl - pl_path)
    ls = 1.0 if denom == 0 else epl / denom
    return pc * ls


@metric("cls", label="CLS", unit="fraction", higher_is_better=True, requires_gt=True, description="coverage weighted by length score")
def cls(ctx: MetricContext) -> np.ndarray:
    """CLS for every episode with gt, vectorized over episodes (see coverage_weighted_length_score)."""
    out = np.full(len(ctx), np.nan)
    idx = _with_gt(ctx)
    if not len(idx):
        return out
    coverage = ctx.path_reference[1]
    cov = [coverage[i] for i in idx]
    counts = np.array([len(c) for c in cov])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pc = np.add.reduceat(np.exp(-np.concatenate(cov) / ctx.success_distance), starts) / counts
    pl_ref = polyline_lengths([ctx.episodes[i].gt_locations for i in idx])
    pl_path = polyline_lengths([ctx.unique_paths[i] for i in idx])
    epl = pc * pl_ref
    denom = epl + np.abs(epl - pl_path)
    with np.errstate(invalid="ignore", divide="ignore"):
        ls = np.where(denom == 0, 1.0, epl / np.where(denom == 0, 1.0, denom))
    out[idx] = pc * ls
    return out
