"""Navigation metrics with VLN-CE semantics (habitat-lab / VLN-CE measures).

p_0 is the start, p_t the position after action t, d the distance provider's distance to goal; SPL's
d0 is the episode file's geodesic start-to-goal distance (``info.geodesic_distance``) where it has one.
"""

from __future__ import annotations

import numpy as np

from evaltool.metrics.context import MetricContext
from evaltool.metrics.registry import metric


@metric("ne", label="NE", unit="m", higher_is_better=False, description="navigation error d(p_T, g)")
def navigation_error(ctx: MetricContext) -> np.ndarray:
    return np.array([d[-1] for d in ctx.distances_to_goal])


@metric("sr", label="SR", unit="fraction", higher_is_better=True, needs=("ne",), description="success: STOP called and NE < 3 m (NE = inf: 0)")
def success(ctx: MetricContext) -> np.ndarray:
    ne = ctx.value("ne")
    stopped = np.array([t.stop_called for t in ctx.trajectories], dtype=bool)
    with np.errstate(invalid="ignore"):
        out = (stopped & (ne < ctx.success_distance)).astype(float)
    out[np.isnan(ne)] = np.nan  # unknown; an infinite NE (end unreachable) is a failure, as in habitat
    return out


@metric("oracle_ne", label="oracle NE", unit="m", higher_is_better=False, description="oracle navigation error min_t d(p_t, g)")
def oracle_navigation_error(ctx: MetricContext) -> np.ndarray:
    dists = ctx.distances_to_goal
    counts = np.array([len(d) for d in dists])
    return np.minimum.reduceat(np.concatenate(dists), np.cumsum(counts) - counts)


@metric("osr", label="OSR", unit="fraction", higher_is_better=True, needs=("oracle_ne",), description="oracle success: min_t d(p_t, g) < 3 m")
def oracle_success(ctx: MetricContext) -> np.ndarray:
    one = ctx.value("oracle_ne")
    with np.errstate(invalid="ignore"):
        out = (one < ctx.success_distance).astype(float)
    out[np.isnan(one)] = np.nan  # an infinite oracle NE (never reachable) is a failure
    return out


@metric("pl", label="PL", unit="m", higher_is_better=False, description="path length: sum of 3-D step lengths")
def path_length(ctx: MetricContext) -> np.ndarray:
    return polyline_lengths([t.positions for t in ctx.trajectories])


def polyline_lengths(paths: list[np.ndarray]) -> np.ndarray:
    """Total 3-D length of each polyline, in one vectorized pass over all of them.

    Each polyline's length is the sum of its own segments only (``np.add.reduceat`` per polyline),
    never a difference of a running sum over all of them, so no path changes another's length.
    """
    if not paths:
        return np.zeros(0)
    counts = np.array([len(p) for p in paths])
    pts = np.concatenate(paths)
    seg = np.empty(len(pts))
    seg[:-1] = np.sqrt((np.diff(pts, axis=0) ** 2).sum(axis=1))
    starts = np.cumsum(counts) - counts
    seg[starts[1:] - 1] = 0.0  # the joins between consecutive polylines
    seg[-1] = 0.0
    return np.add.reduceat(seg, starts)


@metric("steps", label="steps", unit="steps", higher_is_better=False, description="actions taken (unknown for a log of poses without actions)")
def steps_taken(ctx: MetricContext) -> np.ndarray:
    return np.array([np.nan if actions_unknown(t) else t.steps for t in ctx.trajectories], dtype=float)


def actions_unknown(traj) -> bool:
    """Whether the trajectory records poses but no action (an imported robot log: odometry samples)."""
    logged = traj.extras.get("action_logged")
    return logged is not None and len(logged) > 1 and not bool(np.any(logged[1:]))


@metric("d0", label="d0", unit="m", higher_is_better=False,
        description="start-to-goal distance: the episode's info.geodesic_distance, else d(p_0, g)")
def start_distance(ctx: MetricContext) -> np.ndarray:
    return ctx.start_distances


@metric("spl", label="SPL", unit="fraction", higher_is_better=True, needs=("sr", "d0", "pl"), description="success weighted by path length")
def spl(ctx: MetricContext) -> np.ndarray:
    sr, d0, pl = ctx.value("sr"), ctx.value("d0"), ctx.value("pl")
    denom = np.maximum(d0, pl)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = sr * d0 / denom
    out[(denom == 0) & np.isfinite(sr)] = 0.0
    out[sr == 0] = 0.0  # a failure scores 0 whatever its distances (habitat: success * ...)
    return out
