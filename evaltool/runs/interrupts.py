"""SIGINT and SIGTERM during a long command (``run``, ``ablate``, ``replay``): one exception, raised once.

Inside :func:`interruptible`, either signal raises :class:`Interrupted` (a ``KeyboardInterrupt``, so
every ``except KeyboardInterrupt`` treats SIGTERM as Ctrl-C) in the main thread; a second signal
while the command cleans up is ignored, so the cleanup that marks the manifest ``interrupted`` is not
itself cut short. Inside :func:`critical` (the writes that finish one episode: its prediction, then
its row) a signal waits until the block ends, so an episode is either wholly on disk or not at all.
The CLI exits ``128 + signal`` (130 for SIGINT, 143 for SIGTERM).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal; ``detail`` says what was kept and how to continue."""

    def __init__(self, signum: int = signal.SIGINT, detail: str = ""):
        super().__init__(signum, detail)
        self.signum = int(signum)
        self.detail = detail

    @property
    def signal_name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_status(self) -> int:
        return 128 + self.signum

    def with_detail(self, detail: str) -> Interrupted:
        return Interrupted(self.signum, detail)

    def __str__(self) -> str:
        return f"by {self.signal_name}" + (f"; {self.detail}" if self.detail else "")


def as_interrupted(exc: BaseException) -> Interrupted | None:
    """``exc`` as an :class:`Interrupted` (a plain ``KeyboardInterrupt`` is SIGINT); ``None`` for others."""
    if isinstance(exc, Interrupted):
        return exc
    if isinstance(exc, KeyboardInterrupt):
        return Interrupted(signal.SIGINT)
    return None


class _State:
    def __init__(self):
        self.active = 0  # nesting depth of interruptible()
        self.fired: int | None = None  # the signal already raised (later ones are ignored)
        self.critical = 0
        self.pending: int | None = None  # a signal that arrived inside critical()


_STATE = _State()


def _handler(signum, frame) -> None:
    st = _STATE
    if st.fired is not None or st.pending is not None:
        return
    if st.critical:
        st.pending = signum
        return
    st.fired = signum
    raise Interrupted(signum)


@contextmanager
def interruptible() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` once (main thread only; a signal the process was
    started ignoring stays ignored). A nested use is the outer one."""
    st = _STATE
    if threading.current_thread() is not threading.main_thread() or st.active:
        yield
        return
    previous = {}
    for s in SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:
            previous[s] = signal.signal(s, _handler)
    st.active, st.fired, st.pending, st.critical = 1, None, None, 0
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)  # None: a handler not set from Python
        st.active, st.fired, st.pending, st.critical = 0, None, None, 0


@contextmanager
def critical(*, hold: bool = False) -> Iterator[None]:
    """A signal inside the block is raised when the block ends, not inside it; with ``hold`` it waits
    further, for the next :func:`checkpoint` (or the end of the next ``critical()`` block)."""
    st = _STATE
    st.critical += 1
    try:
        yield
    finally:
        st.critical -= 1
    if not hold:
        checkpoint()


def checkpoint() -> None:
    """Raise a signal that arrived inside :func:`critical` (outside any such block)."""
    st = _STATE
    if not st.critical and st.pending is not None and st.fired is None:
        signum, st.pending = st.pending, None
        st.fired = signum
        raise Interrupted(signum)
