"""evaltool.runs.interrupts with real signals sent to this process."""

from __future__ import annotations

import os
import signal

import pytest

from evaltool.runs.interrupts import Interrupted, checkpoint, critical, interruptible


def _send(signum: int) -> None:
    os.kill(os.getpid(), signum)  # delivered before the next bytecode of the main thread


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_raises_interrupted_once_and_the_handlers_come_back(signum, status):
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    cleaned = []
    with pytest.raises(Interrupted) as info:
        with interruptible():
            try:
                _send(signum)
                pytest.fail("the signal did not interrupt")
            finally:
                _send(signum)  # a second signal during the cleanup is ignored
                cleaned.append(True)
    assert cleaned == [True]
    assert info.value.signum == signum and info.value.exit_status == status and isinstance(info.value, KeyboardInterrupt)
    assert str(info.value) == f"by {signal.Signals(signum).name}"
    assert str(info.value.with_detail("3 kept")) == f"by {signal.Signals(signum).name}; 3 kept"
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_a_signal_inside_critical_waits_for_the_end_of_the_block():
    done = []
    with pytest.raises(Interrupted):
        with interruptible():
            with critical():
                _send(signal.SIGTERM)
                done.append("after the signal, inside the block")
            done.append("never: raised as the block ended")
    assert done == ["after the signal, inside the block"]


def test_hold_keeps_the_signal_for_the_next_checkpoint():
    done = []
    with pytest.raises(Interrupted):
        with interruptible():
            with critical(hold=True):
                _send(signal.SIGINT)
            done.append("between the block and the checkpoint")
            checkpoint()
            done.append("never")
    assert done == ["between the block and the checkpoint"]


def test_a_signal_the_process_ignores_stays_ignored():
    old = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with interruptible():
            _send(signal.SIGTERM)  # ignored, as the process was told before the command started
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, old)
