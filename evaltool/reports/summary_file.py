"""Reading a run folder's ``summary.json`` (the ``evaltool score --format json`` object), checked.

Every field a report reads is validated before any table is built: ``metrics`` {name: number or null}
with rates as fractions in [0, 1] (a 7.5 is not 750 %), ``ci95`` {name: [lo, hi]}, ``episodes`` a
count, ``dtw`` / ``distance`` text. A bad value is one DataError naming the file and the field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from evaltool.errors import DataError
from evaltool.io.jsonfiles import load_json
from evaltool.metrics.registry import METRICS


def _number_or_none(value: Any) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value))


def read_summary(path: str | Path) -> dict[str, Any]:
    """The parsed, validated summary object."""
    p = Path(path)
    doc = load_json(p)
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise DataError("not a score summary: expected an object with a 'metrics' object", path=p)
    for name, value in doc["metrics"].items():
        if not _number_or_none(value):
            raise DataError(f"metrics.{name} = {value!r}: expected a finite number or null", path=p)
        if value is not None and name in METRICS and METRICS.get(name).is_rate and not 0.0 <= value <= 1.0:
            raise DataError(f"metrics.{name} = {value!r}: a rate must be a fraction in [0, 1]", path=p)
    ci95 = doc.get("ci95", {})
    if not isinstance(ci95, dict):
        raise DataError("ci95: expected an object {metric: [lo, hi]}", path=p)
    for name, pair in ci95.items():
        if not isinstance(pair, (list, tuple)) or len(pair) != 2 or not all(_number_or_none(v) for v in pair):
            raise DataError(f"ci95.{name} = {pair!r}: expected [lo, hi] numbers or nulls", path=p)
    episodes = doc.get("episodes", 0)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise DataError(f"episodes = {episodes!r}: expected a count >= 0", path=p)
    for key in ("dtw", "distance"):
        if doc.get(key) is not None and not isinstance(doc[key], str):
            raise DataError(f"{key} = {doc[key]!r}: expected text", path=p)
    return doc
