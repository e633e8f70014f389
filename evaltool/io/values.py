"""Checked conversions of JSON values into arrays: one clear DataError for a wrong shape or a
non-finite coordinate, naming the file, the record and the field."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import DataError

#: largest coordinate magnitude accepted (m): 100 km is beyond any scene (indoor or city-scale); a
#: larger value is a unit or parsing mistake, and squares of values near 1e154 overflow to inf
MAX_ABS_COORDINATE = 1.0e5


def has_bool(value: Any) -> bool:
    """Whether a (nested) list of numbers holds a JSON boolean (numpy would read true as 1.0)."""
    if type(value) is bool:
        return True
    if isinstance(value, (list, tuple)):
        if value and isinstance(value[0], (list, tuple)):
            return any(type(c) is bool for row in value if isinstance(row, (list, tuple)) for c in row)
        return any(type(c) is bool for c in value)
    return False


def _check_range(arr: np.ndarray, *, path: str | Path, record: object, what: str) -> None:
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{what}[{i}]: non-finite coordinate {arr[i].tolist()}", path=path, record=record)
    far = (np.abs(arr) > MAX_ABS_COORDINATE).any(axis=1)
    if far.any():
        i = int(np.argmax(far))
        raise DataError(f"{what}[{i}]: coordinate {arr[i].tolist()} beyond ±{MAX_ABS_COORDINATE:g} m", path=path, record=record)


def as_points(value: Any, *, path: str | Path, record: object, what: str, allow_empty: bool = False) -> np.ndarray:
    """(N, 3) float64 array from a list of [x, y, z] (finite numbers within ±MAX_ABS_COORDINATE, no booleans)."""
    if has_bool(value):
        raise DataError(f"{what}: expected numbers [x, y, z], found a boolean", path=path, record=record)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{what}: expected a list of [x, y, z] numbers", path=path, record=record) from None
    if arr.size == 0 and allow_empty:
        return arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise DataError(f"{what}: expected shape (N, 3), found {arr.shape}", path=path, record=record)
    if len(arr) == 0:
        raise DataError(f"{what}: empty", path=path, record=record)
    _check_range(arr, path=path, record=record, what=what)
    return arr


def bulk_points(lists: list[Any]) -> list[np.ndarray] | None:
    """Many lists of [x, y, z] as (N_k, 3) arrays (views into one array), converted in one call;
    ``None`` when any list is empty, malformed or non-finite, so that the caller can check record by
    record and name the bad one."""
    if not lists or not all(type(v) is list and v for v in lists):
        return None
    rows = [p for v in lists for p in v]
    try:
        flat = np.array(rows, dtype=float)
    except (TypeError, ValueError):
        return None
    if flat.ndim != 2 or flat.shape[1] != 3 or not np.isfinite(flat).all() or np.abs(flat).max() > MAX_ABS_COORDINATE:
        return None
    if (flat == 1.0).any() or (flat == 0.0).any():  # a JSON true / false reads as 1.0 / 0.0
        if has_bool(rows):
            return None
    ends = np.cumsum([len(v) for v in lists])
    return np.split(flat, ends[:-1])


def _floats(value: Any, n: int) -> list[float] | None:
    """``value`` as a list of ``n`` floats, or None when it is not such a list (pure Python: fast for
    the short vectors an episode file holds thousands of)."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        return None
    try:
        return [float(v) for v in value]
    except (TypeError, ValueError):
        return None


def as_point(value: Any, *, path: str | Path, record: object, what: str) -> np.ndarray:
    """(3,) float64 array from [x, y, z]."""
    vals = _floats(value, 3)
    if vals is None:
        shape = np.shape(value) if isinstance(value, (list, tuple)) else type(value).__name__
        raise DataError(f"{what}: expected 3 numbers [x, y, z], found {shape}", path=path, record=record)
    if any(type(v) is bool for v in value):
        raise DataError(f"{what}: expected numbers [x, y, z], found a boolean", path=path, record=record)
    if not all(math.isfinite(v) for v in vals):
        raise DataError(f"{what}: non-finite coordinate {vals}", path=path, record=record)
    if any(abs(v) > MAX_ABS_COORDINATE for v in vals):
        raise DataError(f"{what}: coordinate {vals} beyond ±{MAX_ABS_COORDINATE:g} m", path=path, record=record)
    return np.array(vals)


def as_quaternion(value: Any, *, path: str | Path, record: object, what: str) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w); a norm off by more than 1e-3 is an error."""
    vals = _floats(value, 4)
    if vals is None or any(type(v) is bool for v in value) or not all(math.isfinite(v) for v in vals):
        raise DataError(f"{what}: expected 4 finite numbers [x, y, z, w], found {value!r}", path=path, record=record)
    norm = math.sqrt(sum(v * v for v in vals))
    if abs(norm - 1.0) > 1e-3:
        raise DataError(f"{what}: quaternion norm is {norm:.6f}, expected 1", path=path, record=record)
    return tuple(v / norm for v in vals)  # type: ignore[return-value]


def require(obj: Any, key: str, *, path: str | Path, record: object, kind: type | tuple[type, ...] = object) -> Any:
    """``obj[key]``, which must exist (and be of ``kind``)."""
    if not isinstance(obj, dict):
        raise DataError(f"expected an object, found {type(obj).__name__}", path=path, record=record)
    if key not in obj:
        raise DataError(f"missing field {key!r}", path=path, record=record)
    val = obj[key]
    if kind is not object and not isinstance(val, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise DataError(f"field {key!r}: expected {names}, found {type(val).__name__}", path=path, record=record)
    return val
