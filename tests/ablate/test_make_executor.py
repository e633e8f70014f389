"""`make ablations EXECUTOR=ray ADDRESS=HOST:PORT`: the suite on a Ray cluster in one command; a bad
setting is one line and a failed make before any work."""

from __future__ import annotations

import shutil

import pytest

from tests.test_makefile import make

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")


def _ablate_command(*settings: str) -> list[str]:
    done = make("-n", "ablations", *settings)
    assert done.returncode == 0, done.stderr
    return next(line for line in done.stdout.splitlines() if " ablate " in line).split()


def test_executor_and_address_reach_the_suites_command():
    words = _ablate_command("EXECUTOR=ray", "ADDRESS=10.0.0.1:6379", "QUICK=1")
    at = words.index("--executor")
    assert words[at:at + 4] == ["--executor", "ray", "--address", "10.0.0.1:6379"]
    assert "--executor" not in _ablate_command("QUICK=1")  # the default: the local pool
    words = _ablate_command("EXECUTOR=ray")
    assert "--address" not in words and words[words.index("--executor") + 1] == "ray"  # a local Ray instance


@pytest.mark.parametrize(("settings", "says"), [
    (("EXECUTOR=dask",), "EXECUTOR=dask: expected local or ray"),
    (("ADDRESS=10.0.0.1:6379",), "ADDRESS=10.0.0.1:6379 is a Ray cluster's: give EXECUTOR=ray too"),
])
def test_a_bad_executor_setting_is_one_line_before_any_work(settings, says):
    done = make("ablations", *settings)
    assert done.returncode != 0
    mine = [line for line in done.stderr.splitlines() if not line.startswith("make")]
    assert mine == [says], done.stderr
    assert "ablate" not in done.stdout  # the suite never started
