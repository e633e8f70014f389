"""Shared test fixtures. Real data lives in ../shared/data, located via EVALTOOL_SHARED_DATA."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def shared_data_dir() -> Path | None:
    env = os.environ.get("EVALTOOL_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[2] / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real shared data folder; skips the test (with the reason) when it is absent."""
    d = shared_data_dir()
    if d is None:
        pytest.skip("shared real data not found: set EVALTOOL_SHARED_DATA to ../shared/data")
    return d


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory):
    """(run folder, bench) of a recorded sparsenav-oracle run of the tiny benchmark (frontier+front, every
    frame as exact 32FC1 depth, with visibility truth): the input of the replay and truth tests."""
    from tests.replay_fixtures import record_run

    return record_run(tmp_path_factory.mktemp("replay-run"))


# --- the bad-input suite's tally: cases marked ``@pytest.mark.bad_input(CLASS, COMMAND)`` -------------
#: the classes of docs/errors.md ("Classes of bad input"); a case names one of them
BAD_INPUT_CLASSES = ("outputs", "names", "inputs", "filesystem", "signals", "integrity", "secrets", "vlm-setup",
                     "gate", "scoring")

_bad_input_cases: dict[str, tuple[str, str]] = {}
_bad_input_outcomes: dict[str, str] = {}


def pytest_collection_modifyitems(config, items):
    for item in items:
        mark = item.get_closest_marker("bad_input")
        if mark is None:
            continue
        cls, command = mark.args
        if cls not in BAD_INPUT_CLASSES:
            raise pytest.UsageError(f"{item.nodeid}: bad_input class {cls!r} is not one of {', '.join(BAD_INPUT_CLASSES)}")
        _bad_input_cases[item.nodeid] = (cls, command)


def pytest_runtest_logreport(report):
    if report.nodeid not in _bad_input_cases:
        return
    if report.when == "call" or report.outcome != "passed":
        previous = _bad_input_outcomes.get(report.nodeid)
        if previous in (None, "passed"):
            _bad_input_outcomes[report.nodeid] = report.outcome


def pytest_terminal_summary(terminalreporter):
    """Counts of the bad-input cases that ran, per class and command (passed / failed / skipped)."""
    if not _bad_input_outcomes:
        return
    counts: dict[tuple[str, str], dict[str, int]] = {}
    for nodeid, outcome in _bad_input_outcomes.items():
        row = counts.setdefault(_bad_input_cases[nodeid], {"passed": 0, "failed": 0, "skipped": 0})
        row[outcome] = row.get(outcome, 0) + 1
    tr = terminalreporter
    tr.section("bad-input cases per class and command")
    tr.write_line(f"{'class':<12} {'command':<10} {'passed':>6} {'failed':>6} {'skipped':>7}")
    for (cls, command), row in sorted(counts.items()):
        tr.write_line(f"{cls:<12} {command:<10} {row['passed']:>6} {row['failed']:>6} {row['skipped']:>7}")
    total = {k: sum(r[k] for r in counts.values()) for k in ("passed", "failed", "skipped")}
    tr.write_line(f"{'all':<12} {'':<10} {total['passed']:>6} {total['failed']:>6} {total['skipped']:>7}")
