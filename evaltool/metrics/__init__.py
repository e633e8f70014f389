"""Metrics (VLN-CE navigation metrics, DTW family, distance providers, aggregation).

Depends only on numpy and the standard library (the graph provider imports scipy lazily). Importing
the package registers the built-in metrics in :data:`evaltool.metrics.registry.METRICS` (the
scorer's and the perception metrics of a run's per-episode rows).
"""

from evaltool.metrics import fidelity, navigation, rows  # noqa: F401  (register the built-in metrics)
