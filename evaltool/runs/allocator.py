"""glibc's allocator kept from handing a frame's freed arrays back to the kernel between frames.

Each action allocates and frees dozens of arrays of 0.1-2 MB (depth pixels, rays, point columns).
With glibc's defaults, blocks past the mmap threshold are ``mmap``-ed and ``munmap``-ed one by one
and the heap top above 128 KiB is trimmed after frees, so every frame's arrays fault their pages
in afresh: measured here, that was a third of the obstacle-map update on replayed frames (2.44 ->
1.64 ms per gen-r2r frame), a tenth of one whole ``evaltool run`` (10 ``sparsenav-oracle`` episodes)
and within the noise of another (12 rule-based episodes), for 3 MB more peak RSS
(docs/performance.md). Raising both thresholds keeps that memory in the process for reuse;
allocation never changes a result.

:func:`keep_freed_memory` applies it in the process it runs in (a run session, ``evaltool ablate``'s
and each worker process call it); ``speed.malloc_tuning: false`` (or ``$EVALTOOL_MALLOC_TUNING=0``,
:mod:`evaltool.runs.speed`) keeps glibc's defaults. Other C libraries (macOS, musl) are left as they are.
"""

from __future__ import annotations

import ctypes
import os

#: glibc's ``mallopt`` parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: blocks below this come from the heap (glibc's own dynamic threshold caps at 32 MiB on 64-bit)
MMAP_THRESHOLD = 32 << 20
#: free memory at the heap top kept up to this before it is returned to the kernel
TRIM_THRESHOLD = 64 << 20

_applied: bool | None = None


def _glibc() -> bool:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc")
    except (AttributeError, ValueError, OSError):  # not glibc, or no confstr (Windows)
        return False


def keep_freed_memory(enabled: bool = True) -> bool:
    """Raise glibc's mmap and trim thresholds in this process (once) when ``enabled``; True when they are raised."""
    global _applied
    if not enabled:
        return False
    if _applied is None:
        _applied = False
        if _glibc():
            try:
                mallopt = ctypes.CDLL(None).mallopt
            except (OSError, AttributeError):
                return False
            mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
            _applied = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    return _applied
