"""The ablation session's progress line on stderr: episodes done of the session's pending ones, the
episodes per second of the whole session (every worker, local or on every node of a Ray cluster),
the estimated time left and where the work runs, e.g.

    ablate: 120/2400 episodes (5 %), 1.62 episodes/s, ETA 23 min 27 s, 1 min 14 s elapsed [ray at head:6379: 2 nodes, 2 CPUs]

One line when the work starts, then at most one every :data:`EVERY` seconds (plain lines, no carriage
returns: readable in a log file), and one when the last episode is in. The rate is the episodes of
this session over its seconds so far (resumed episodes are not counted); the ETA is the episodes left
at that rate ("unknown" before the first episode is in: a Ray unit's episodes arrive when it ends).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

#: the fewest seconds between two progress lines
EVERY = 10.0


def duration(seconds: float) -> str:
    """``seconds`` as ``1 h 02 min``, ``3 min 58 s`` or ``12 s``."""
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60} s"
    return f"{s} s"


class ProgressLine:
    """``update(n)`` per finished episode(s), ``close()`` at the end; ``clock`` is read for every
    update (``time.monotonic`` unless given)."""

    def __init__(self, total: int, *, where: str = "", stream: TextIO | None = None, every: float = EVERY,
                 clock: Callable[[], float] = time.monotonic):
        self.total, self.where, self.every, self.clock = total, where, every, clock
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.t0 = clock()
        self._last: float | None = None
        self._written = -1
        self._write(self.t0)

    def line(self, now: float) -> str:
        """The progress line at time ``now``."""
        secs = now - self.t0
        rate = self.done / secs if secs > 0 else 0.0
        left = self.total - self.done
        eta = "0 s" if left <= 0 else (duration(left / rate) if rate > 0 else "unknown")
        pct = 100.0 * self.done / self.total if self.total else 100.0
        where = f" [{self.where}]" if self.where else ""
        return (f"ablate: {self.done}/{self.total} episodes ({pct:.0f} %), {rate:.2f} episodes/s, ETA {eta}, "
                f"{duration(secs)} elapsed{where}")

    def _write(self, now: float) -> None:
        print(self.line(now), file=self.stream, flush=True)
        self._last, self._written = now, self.done

    def update(self, n: int = 1) -> None:
        """``n`` more episodes done: a line when :data:`EVERY` seconds have passed or the work is done."""
        self.done += n
        now = self.clock()
        if self.done >= self.total or self._last is None or now - self._last >= self.every:
            self._write(now)

    def close(self) -> None:
        """A last line, unless the last one written already says as many episodes."""
        if self._written != self.done:
            self._write(self.clock())
