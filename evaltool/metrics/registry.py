"""The metric registry: each metric declares its unit, direction, aggregation and what it needs.

A metric is a pure function of recorded episodes: it takes a :class:`MetricContext` (episodes,
trajectories, the distance provider, the DTW mode) and returns one value per episode. Metrics that
need other metrics (SPL needs success) declare them in ``needs`` and read them with
``ctx.value(name)``; each value is computed once per context.

Families: navigation (:mod:`evaltool.metrics.navigation`: sr, spl, ne, osr, oracle_ne, pl, steps),
path fidelity (:mod:`evaltool.metrics.fidelity`: ndtw, sdtw, cls), and perception (trigger precision /
recall, landmark localization error, perception cost), which the perception work registers here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from evaltool.registry import Registry

if TYPE_CHECKING:
    from evaltool.metrics.context import MetricContext


@dataclass(frozen=True)
class MetricSpec:
    """A registered metric.

    Attributes:
        name: registry key and column name.
        fn: ``fn(ctx) -> (n_episodes,)`` float array (NaN where it cannot be computed).
        unit: ``"fraction"`` (rates in [0, 1]), ``"m"``, ``"steps"``, ...
        higher_is_better: direction, shown as an arrow in tables.
        needs: names of metrics this one reads through ``ctx.value``.
        requires_gt: whether it needs the gt file's dense locations.
        aggregation: how per-episode values combine (``"mean"``).
        description: one line for ``evaltool metrics``-style listings and table captions.
    """

    name: str
    fn: Callable[[MetricContext], np.ndarray]
    unit: str
    higher_is_better: bool
    needs: tuple[str, ...] = ()
    requires_gt: bool = False
    aggregation: str = "mean"
    description: str = ""

    @property
    def is_rate(self) -> bool:
        return self.unit == "fraction"


METRICS: Registry[MetricSpec] = Registry("metric", base=MetricSpec)


def metric(
    name: str,
    *,
    unit: str,
    higher_is_better: bool,
    needs: tuple[str, ...] = (),
    requires_gt: bool = False,
    description: str = "",
):
    """Decorator registering ``fn(ctx) -> array`` as metric ``name``."""

    def decorator(fn):
        METRICS.add(
            name,
            MetricSpec(
                name=name,
                fn=fn,
                unit=unit,
                higher_is_better=higher_is_better,
                needs=needs,
                requires_gt=requires_gt,
                description=description or (fn.__doc__ or "").strip().splitlines()[0],
            ),
        )
        return fn

    return decorator
