"""Checked conversions of JSON values into arrays: one clear DataError for a wrong shape or a
non-finite coordinate, naming the file, the record and the field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from evaltool.errors import DataError


def as_points(value: Any, *, path: str | Path, record: object, what: str, allow_empty: bool = False) -> np.ndarray:
    """(N, 3) float64 array from a list of [x, y, z]."""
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
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{what}[{i}]: non-finite coordinate {arr[i].tolist()}", path=path, record=record)
    return arr


def as_point(value: Any, *, path: str | Path, record: object, what: str) -> np.ndarray:
    """(3,) float64 array from [x, y, z]."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{what}: expected [x, y, z] numbers", path=path, record=record) from None
    if arr.shape != (3,):
        raise DataError(f"{what}: expected 3 numbers, found shape {arr.shape}", path=path, record=record)
    if not np.isfinite(arr).all():
        raise DataError(f"{what}: non-finite coordinate {arr.tolist()}", path=path, record=record)
    return arr


def as_quaternion(value: Any, *, path: str | Path, record: object, what: str) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w); a norm off by more than 1e-3 is an error."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{what}: expected a quaternion [x, y, z, w]", path=path, record=record) from None
    if arr.shape != (4,) or not np.isfinite(arr).all():
        raise DataError(f"{what}: expected 4 finite numbers [x, y, z, w], found {value!r}", path=path, record=record)
    norm = float(np.linalg.norm(arr))
    if abs(norm - 1.0) > 1e-3:
        raise DataError(f"{what}: quaternion norm is {norm:.6f}, expected 1", path=path, record=record)
    return tuple(float(v) for v in arr / norm)  # type: ignore[return-value]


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
