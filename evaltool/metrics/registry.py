"""The metric registry: each metric declares its unit, direction, label, aggregation and what it needs.

A scorer metric is a pure function of recorded episodes: it takes a :class:`MetricContext` (episodes,
trajectories, the distance provider, the DTW mode) and returns one value per episode. Metrics that
need other metrics (SPL needs success) declare them in ``needs`` and read them with
``ctx.value(name)``; each value is computed once per context, and a metric that needs one that is not
registered, or reads one it does not declare, is an error when it is computed.

Families: navigation (:mod:`evaltool.metrics.navigation`: sr, spl, ne, osr, oracle_ne, pl, steps, d0),
path fidelity (:mod:`evaltool.metrics.fidelity`: dtw, ndtw, sdtw, cls), and the perception metrics read
from a run's per-episode rows (:mod:`evaltool.metrics.rows`: trigger precision / recall, landmark
localization error, perception cost), which have no ``fn``: a run computes them while it runs.

Aggregation over episodes: ``mean`` (of the per-episode values) or ``ratio`` (the sum of a
per-episode numerator over the sum of its denominator, both read from the row's ``perception``
block; :attr:`MetricSpec.ratio`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from evaltool.errors import ConfigError
from evaltool.registry import Registry

if TYPE_CHECKING:
    from evaltool.metrics.context import MetricContext

#: how per-episode values combine into a table's value
AGGREGATIONS = ("mean", "ratio")


@dataclass(frozen=True)
class MetricSpec:
    """A registered metric.

    Attributes:
        name: registry key and column name.
        fn: ``fn(ctx) -> (n_episodes,)`` float array (NaN where it cannot be computed); ``None`` for a
            metric read from a run's per-episode rows.
        unit: ``"fraction"`` (rates in [0, 1]), ``"m"``, ``"steps"``, ...
        higher_is_better: direction, shown as an arrow in tables.
        needs: names of metrics this one reads through ``ctx.value``.
        requires_gt: whether it needs the gt file's dense locations.
        aggregation: how per-episode values combine (:data:`AGGREGATIONS`).
        ratio: for ``ratio``: (numerator, denominator) of the row's ``perception`` block, each a key
            or (the numerator) a function of the block.
        absent: the value of a (not failed) row that records no ``perception`` block, ``None``: unknown.
        label: the name tables show (``SR``, ``nDTW``).
        description: one line for ``evaltool metrics``-style listings and table captions.
    """

    name: str
    fn: Callable[[MetricContext], np.ndarray] | None
    unit: str
    higher_is_better: bool
    needs: tuple[str, ...] = ()
    requires_gt: bool = False
    aggregation: str = "mean"
    ratio: tuple[Any, str] | None = None
    absent: float | None = None
    label: str = ""
    description: str = ""

    def __post_init__(self):
        if self.aggregation not in AGGREGATIONS:
            raise ValueError(f"metric {self.name!r}: aggregation {self.aggregation!r} is not one of {', '.join(AGGREGATIONS)}")
        if (self.aggregation == "ratio") != (self.ratio is not None):
            raise ValueError(f"metric {self.name!r}: a ratio (numerator, denominator) goes with aggregation 'ratio' only")

    @property
    def is_rate(self) -> bool:
        return self.unit == "fraction"

    @property
    def from_rows(self) -> bool:
        """Read from a run's per-episode rows, not computed from trajectories."""
        return self.fn is None


METRICS: Registry[MetricSpec] = Registry("metric", base=MetricSpec)


def metric(
    name: str,
    *,
    unit: str,
    higher_is_better: bool,
    label: str,
    needs: tuple[str, ...] = (),
    requires_gt: bool = False,
    description: str = "",
):
    """Decorator registering ``fn(ctx) -> array`` as metric ``name`` (aggregated by the mean)."""

    def decorator(fn):
        METRICS.add(name, MetricSpec(name=name, fn=fn, unit=unit, higher_is_better=higher_is_better, needs=needs,
                                     requires_gt=requires_gt, label=label,
                                     description=description or (fn.__doc__ or "").strip().splitlines()[0]))
        return fn

    return decorator


def metric_label(name: str) -> str:
    """The name tables show for metric ``name`` (the name itself for anything unregistered)."""
    return METRICS.get(name).label or name if name in METRICS else name


def scorer_metrics() -> list[str]:
    """The metrics computed from trajectories (``evaltool score``), sorted."""
    return [n for n, spec in METRICS.items() if not spec.from_rows]


def scorer_metric(name: str) -> MetricSpec:
    """The spec of a metric the scorer computes; an unknown name or one read from a run's per-episode
    rows is refused with the reason (a user's metric list: one clear line)."""
    spec = METRICS.get(name)
    if spec.from_rows:
        raise ConfigError(f"metric {name!r} is read from a run's per-episode rows (evaltool ablate tables), not computed "
                          f"from trajectories; the scorer's metrics: {', '.join(scorer_metrics())}")
    return spec
