"""A metric's values in a run's per-episode rows, and their aggregate over episodes.

What a metric is (its aggregation, its pooled counts, its value in a row without a ``perception``
block) is the metric registry's (:data:`evaltool.metrics.registry.METRICS`); this module reads it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from evaltool.metrics.registry import METRICS, MetricSpec
from evaltool.reports import stats

#: failure categories, in the order a failed episode is assigned to the first that applies
FAILURES = ("success", "error", "stopped too far", "off the map", "stuck", "landmark never grounded", "step limit")
#: follower outcomes ``stuck`` + ``budget`` at or above this count make a step-limit failure "stuck"
STUCK_OUTCOMES = 10


def _spec(name: str) -> MetricSpec | None:
    return METRICS.get(name) if name in METRICS else None


def is_pooled(name: str) -> bool:
    """Whether the metric aggregates as a ratio of per-episode sums (no paired per-episode test)."""
    spec = _spec(name)
    return spec is not None and spec.aggregation == "ratio"


def row_value(row: dict[str, Any], name: str) -> float | None:
    """A metric of one per-episode row: the row's key, else its ``stats`` or ``perception`` entry."""
    for src in (row, row.get("stats") or {}, row.get("perception") or {}):
        if isinstance(src, dict) and name in src:
            v = src[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return None
            return float(v) if math.isfinite(v) else None
    spec = _spec(name)
    if (spec is not None and spec.absent is not None and row.get("status", "ok") != "failed"
            and not isinstance(row.get("perception"), dict)):
        return spec.absent  # e.g. no segmentation ran (semantic scope none): no perception cost
    return None


def _pooled_parts(row: dict[str, Any], name: str) -> tuple[float, float] | None:
    p = row.get("perception")
    if not is_pooled(name) or not isinstance(p, dict):
        return None
    num, den = METRICS.get(name).ratio
    try:
        d = float(p[den])
        n = float(num(p) if callable(num) else p[num]) if d > 0 else 0.0
    except (KeyError, TypeError, ValueError):
        return None
    return (n, d) if math.isfinite(n) and math.isfinite(d) else None


def episode_value(row: dict[str, Any], name: str, *, undefined: float | None = None) -> float | None:
    """One episode's value of a metric: for a ``ratio`` metric with per-episode counts the episode's
    own ratio (``undefined`` when its denominator is 0), else :func:`row_value` (``None`` when the row
    does not record it)."""
    parts = _pooled_parts(row, name)
    if parts is not None:
        return parts[0] / parts[1] if parts[1] > 0 else undefined
    return row_value(row, name)


def aggregate(rows: Sequence[dict[str, Any]], name: str, *, n_boot: int = stats.N_BOOT
              ) -> tuple[float | None, tuple[float, float] | None, int]:
    """(value, 95% CI, episodes counted) of a metric over per-episode rows: the mean of the per-episode
    values, or for a ``ratio`` metric with per-episode counts the ratio of their sums (episodes
    resampled for the interval)."""
    parts = [_pooled_parts(r, name) for r in rows]
    if is_pooled(name) and any(x is not None for x in parts):
        num = np.array([x[0] for x in parts if x is not None])
        den = np.array([x[1] for x in parts if x is not None])
        if den.sum() <= 0:
            return None, None, len(num)
        ci = stats.bootstrap_ratio_ci(num, den, n_boot=n_boot, seed=0)
        return float(num.sum() / den.sum()), ci, len(num)
    finite = [v for v in (row_value(r, name) for r in rows) if v is not None]
    if not finite:
        return None, None, 0
    return sum(finite) / len(finite), stats.bootstrap_ci(finite, n_boot=n_boot, seed=0), len(finite)


def failure_category(row: dict[str, Any]) -> str:
    """The row's category of :data:`FAILURES`."""
    st = row.get("stats") or {}
    if row.get("status") == "failed":
        return "error"
    if row.get("sr") == 1:
        return "success"
    if row.get("reason") == "stop":
        return "stopped too far"
    if st.get("agent-off-map", 0):
        return "off the map"
    if st.get("follower-stuck", 0) + st.get("follower-budget", 0) >= STUCK_OUTCOMES:
        return "stuck"
    per = row.get("perception") if isinstance(row.get("perception"), dict) else {}
    if st.get("final_landmark_grounded") is False or (per.get("queried_landmarks") and per.get("never_localized_share") == 1):
        return "landmark never grounded"
    return "step limit"


def fmt_value(name: str, value: float | None, *, signed: bool = False) -> str:
    """A metric's value as the tables print it: rates in % with one decimal, others with two."""
    if value is None:
        return "–"
    rate = METRICS.get(name).is_rate
    v = value * 100 if rate else value
    return f"{v:+.1f}" if (signed and rate) else f"{v:+.2f}" if signed else f"{v:.1f}" if rate else f"{v:.2f}"
