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
