"""The speed settings of a run: how fast it goes, never what it gives.

:class:`SpeedConfig` is the ``speed:`` block of a run config (:class:`~evaltool.runs.config.RunConfig`);
none of its fields is part of a run's ``config_hash``, because none changes a result (the suite's rows
and predictions are byte-identical under any of them). Three environment variables override the
config's values, and are read here only (:func:`with_environment`), once per ``evaltool run`` or
``evaltool ablate`` before any work; a bad value is one line naming the variable:

- ``EVALTOOL_CAST_THREADS``: :attr:`SpeedConfig.cast_threads`;
- ``EVALTOOL_FRAME_CACHE_MB``: :attr:`SpeedConfig.frame_cache_mb`;
- ``EVALTOOL_MALLOC_TUNING``: :attr:`SpeedConfig.malloc_tuning` (``1`` or ``0``).

What the settings do is described in docs/performance.md.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace

from evaltool.errors import ConfigError

#: environment variable: threads per ``cast_rays`` call (overrides ``speed.cast_threads``)
THREADS_ENV = "EVALTOOL_CAST_THREADS"
#: environment variable: the frame cache's size per process in MiB (overrides ``speed.frame_cache_mb``)
CACHE_ENV = "EVALTOOL_FRAME_CACHE_MB"
#: environment variable: ``0`` keeps glibc's allocator defaults, ``1`` tunes it (overrides ``speed.malloc_tuning``)
MALLOC_ENV = "EVALTOOL_MALLOC_TUNING"
#: the frame cache's default size: more than one episode's distinct sparse frames and their map
#: products on RxR-CE's camera (about 110 MiB of frames)
DEFAULT_CACHE_MB = 256.0


@dataclass(frozen=True)
class SpeedConfig:
    """How a run spends time and memory; no field changes a result, none is in the config hash.

    Attributes:
        sparse_frames: render only the depth pixels a policy reads between decisions
            (``Policy.frame_stride``; SparseNav: its map's depth stride, 2 on RxR-CE's camera) and
            whole frames where it needs them; ``false`` renders every frame whole, which only costs
            more rendering. Off while recording episode logs.
        frame_cache_mb: the frame cache's bound per process (MiB; 0: no cache): repeated poses of
            noiseless sparse frames are handed the frame cast before (:mod:`evaltool.frame_cache`).
        cast_threads: threads per ray-casting call (count; 0: open3d's default, every core);
            ``null``: every core in a single process, a pool worker's share (cores // workers, at
            least 1) in ``evaltool ablate --jobs N``, one in a Ray task.
        malloc_tuning: raise glibc's allocator thresholds so that a frame's freed arrays are reused
            instead of faulted in again (:mod:`evaltool.runs.allocator`).
    """

    sparse_frames: bool = True
    frame_cache_mb: float = DEFAULT_CACHE_MB
    cast_threads: int | None = None
    malloc_tuning: bool = True

    def __post_init__(self):
        for name in ("sparse_frames", "malloc_tuning"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected true or false")
        mb = self.frame_cache_mb
        if isinstance(mb, bool) or not isinstance(mb, (int, float)) or not (mb >= 0 and math.isfinite(mb)):
            raise ConfigError(f"frame_cache_mb = {mb!r}: expected a size in MiB >= 0 (0: no frame cache)")
        n = self.cast_threads
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 0):
            raise ConfigError(f"cast_threads = {n!r}: expected a thread count >= 0 (0: every core) or null")

    @property
    def frame_cache_bytes(self) -> int:
        """The frame cache's bound in bytes."""
        return int(self.frame_cache_mb * (1 << 20))

    def threads_for(self, workers: int = 1) -> int:
        """The ``nthreads`` of every ``cast_rays`` call in one of ``workers`` processes sharing this
        machine: :attr:`cast_threads` when set; else 0 (every core) alone, and each worker's share of
        the cores in a pool (with every worker casting on every core the workers only contend)."""
        if self.cast_threads is not None:
            return self.cast_threads
        if workers <= 1:
            return 0
        return max(1, (os.cpu_count() or 1) // workers)


def _threads(raw: str) -> int:
    try:
        n = int(raw)
    except ValueError:
        n = -1
    if n < 0:
        raise ConfigError(f"${THREADS_ENV} = {raw!r}: expected a thread count >= 0 (0: every core)")
    return n


def _cache_mb(raw: str) -> float:
    try:
        mb = float(raw)
    except ValueError:
        mb = -1.0
    if not (mb >= 0 and math.isfinite(mb)):
        raise ConfigError(f"${CACHE_ENV} = {raw!r}: expected a size in MiB >= 0 (0: no frame cache)")
    return mb


def _tuning(raw: str) -> bool:
    if raw not in ("0", "1"):
        raise ConfigError(f"${MALLOC_ENV} = {raw!r}: expected 1 (tune glibc's allocator, the default) or 0 (its defaults)")
    return raw == "1"


#: each override: (its variable, the field it sets, its parser)
OVERRIDES = ((THREADS_ENV, "cast_threads", _threads), (CACHE_ENV, "frame_cache_mb", _cache_mb),
             (MALLOC_ENV, "malloc_tuning", _tuning))


def with_environment(speed: SpeedConfig, environ: Mapping[str, str] | None = None) -> SpeedConfig:
    """``speed`` with the environment's overrides (:data:`OVERRIDES`; unset or empty: the config's value)."""
    environ = os.environ if environ is None else environ
    given = {}
    for var, name, parse in OVERRIDES:
        raw = environ.get(var, "").strip()
        if raw:
            given[name] = parse(raw)
    return replace(speed, **given) if given else speed
