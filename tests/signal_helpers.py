"""Real ``evaltool`` subprocesses stopped by real signals: start, wait for a file to show progress, signal,
and check that nothing of the process group is left running (bounded waits, no timed assertions)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

#: what a user sends: ``kill PID`` (a scheduler, ``timeout``) to the command only; Ctrl-C to its whole group
HOW = {"SIGTERM": (signal.SIGTERM, False), "SIGINT": (signal.SIGINT, True)}
#: bound of every wait for a condition (a loaded machine is slow, not broken)
BOUND_S = 120.0


def start(*args) -> subprocess.Popen:
    """``python -m evaltool ARGS`` in a session (and process group) of its own."""
    return subprocess.Popen([sys.executable, "-m", "evaltool", *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def lines(path: Path) -> int:
    """Complete lines of a file (0 when it does not exist)."""
    try:
        return Path(path).read_text().count("\n")
    except FileNotFoundError:
        return 0


def wait_for(proc: subprocess.Popen, ready: Callable[[], bool], what: str) -> None:
    """Wait (bounded) until ``ready()``; the command must still be running then."""
    deadline = time.monotonic() + BOUND_S
    while time.monotonic() < deadline and proc.poll() is None and not ready():
        time.sleep(0.02)
    if proc.poll() is not None:
        raise AssertionError(f"the command ended (exit {proc.returncode}) before {what}: {proc.stderr.read()[-2000:]}")
    assert ready(), f"never saw {what}"


def stop(proc: subprocess.Popen, how: str) -> tuple[int, str]:
    """Send ``how`` (SIGTERM to the command, SIGINT to its group); (exit status, stderr)."""
    signum, group = HOW[how]
    if group:
        os.killpg(proc.pid, signum)
    else:
        os.kill(proc.pid, signum)
    try:
        _, err = proc.communicate(timeout=BOUND_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError(f"the command did not end after {how}") from None
    return proc.returncode, err


def kill9(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=BOUND_S)


def left_in_group(pgid: int) -> list[int]:
    """Processes of group ``pgid`` still alive (zombies are not), after a bounded wait for them to end."""
    deadline = time.monotonic() + 30.0
    while True:
        alive = []
        for d in Path("/proc").iterdir():
            if not d.name.isdigit():
                continue
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(d.name))
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def strip_timing(obj):
    """``obj`` without wall-clock fields (``seconds``, ``frames_per_s``), recursively."""
    if isinstance(obj, dict):
        return {k: strip_timing(v) for k, v in obj.items() if k not in ("seconds", "frames_per_s")}
    if isinstance(obj, list):
        return [strip_timing(v) for v in obj]
    return obj


def rows(path: Path) -> list[dict]:
    return [strip_timing(json.loads(x)) for x in Path(path).read_text().splitlines()]


def manifest(folder: Path) -> dict:
    return json.loads((Path(folder) / "manifest.json").read_text())
