"""The local executor's pool: workers start before the work is known, and leave nothing behind."""

from __future__ import annotations

import multiprocessing as mp
import time

import pytest

from evaltool.ablate.executors import EXECUTORS, LocalExecutor
from evaltool.ablate.runner import AblateOptions, run_ablations
from evaltool.errors import ConfigError
from tests.ablate.conftest import REFERENCE_TABLE, write_table


def _no_children(timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while mp.active_children() and time.monotonic() < end:
        time.sleep(0.05)
    return not mp.active_children()


def test_a_pool_given_no_work_closes_without_leaving_workers():
    ex = LocalExecutor(jobs=2)
    assert len(ex._procs) == 2 and all(p.is_alive() for p in ex._procs)
    assert list(ex.run("s", {}, [])) == []
    ex.close()
    assert _no_children()
    ex.close()  # twice is harmless


def test_one_job_starts_no_process_and_the_executors_are_registered():
    with LocalExecutor(jobs=1) as ex:
        assert ex._procs == [] and list(ex.run("s", {}, [])) == []
    assert set(EXECUTORS.names()) >= {"local", "ray"}


def test_an_address_is_not_for_the_local_executor():
    with pytest.raises(ConfigError, match="--address is for --executor ray"):
        LocalExecutor(jobs=2, address="127.0.0.1:6379")


def test_a_plan_that_fails_stops_the_workers_already_started(two_bench, tmp_path):
    """The pool starts before the tables are planned: a table that cannot be planned (a split that is
    not built, --no-build) is still one ConfigError, and the started workers are ended."""
    mdir, root = two_bench
    table = write_table(tmp_path / "t.yaml")
    opts = AblateOptions(out=str(tmp_path / "out"), manifest_dir=str(mdir), datasets_root=str(tmp_path / "empty"),
                         jobs=2, progress=False, build=False, episodes=None)
    with pytest.raises(ConfigError, match="is not built"):
        run_ablations([table], opts)
    assert _no_children()


@pytest.mark.slow
def test_more_jobs_than_units_gives_the_same_rows(two_bench, tmp_path):
    """Three workers for two units (two scenes, one run): the third is told there is no work; the rows
    equal one job's."""
    from tests.ablate.test_runner import _all_rows

    mdir, root = two_bench
    table = write_table(tmp_path / "t.yaml", REFERENCE_TABLE)

    def opts(out, jobs):
        return AblateOptions(out=str(tmp_path / out), manifest_dir=str(mdir), datasets_root=str(root), jobs=jobs,
                             progress=False, n_boot=50, episodes=2, reports=False)

    one = run_ablations([table], opts("one", 1))
    three = run_ablations([table], opts("three", 3))
    assert three.episodes_run == 2 and _all_rows(three) == _all_rows(one)
    assert _no_children()
