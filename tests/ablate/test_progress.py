"""The session's progress line: episodes/s and ETA of the whole session, rate-limited, silenced by --quiet;
and which Ray errors count as a unit lost with its node (retried) and which do not."""

from __future__ import annotations

import io

import pytest

from evaltool.ablate.progress import EVERY, ProgressLine, duration
from evaltool.cli.main import main
from tests.ablate.conftest import REFERENCE_TABLE, write_table


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_line_says_rate_eta_and_where_and_is_rate_limited():
    clock, out = Clock(), io.StringIO()
    bar = ProgressLine(40, where="ray at head:6379: 2 nodes, 2 CPUs", stream=out, clock=clock)
    assert out.getvalue() == ("ablate: 0/40 episodes (0 %), 0.00 episodes/s, ETA unknown, 0 s elapsed "
                              "[ray at head:6379: 2 nodes, 2 CPUs]\n")
    clock.now += 8.0
    bar.update(4)  # 8 s after the first line: not yet
    assert len(out.getvalue().splitlines()) == 1
    clock.now += 2.0
    bar.update(1)  # 10 s: 5 episodes in 10 s, 35 left at 0.5/s
    last = out.getvalue().splitlines()[-1]
    assert last.startswith("ablate: 5/40 episodes (12 %), 0.50 episodes/s, ETA 1 min 10 s, 10 s elapsed")
    for _ in range(34):
        clock.now += 0.1
        bar.update(1)
    assert len(out.getvalue().splitlines()) == 2  # 3.4 s later: no line
    clock.now += 0.6
    bar.update(1)  # the last episode: always a line
    assert out.getvalue().splitlines()[-1].startswith("ablate: 40/40 episodes (100 %), 2.86 episodes/s, ETA 0 s, 14 s")
    bar.close()
    assert len(out.getvalue().splitlines()) == 3  # the last line already said 40


def test_close_writes_what_the_last_line_did_not_say():
    clock, out = Clock(), io.StringIO()
    bar = ProgressLine(10, stream=out, clock=clock)
    clock.now += EVERY + 1
    bar.update(1)
    clock.now += 1
    bar.update(2)
    bar.close()  # an interrupted session: its last count is said
    assert [line.split(",")[0] for line in out.getvalue().splitlines()] == [
        "ablate: 0/10 episodes (0 %)", "ablate: 1/10 episodes (10 %)", "ablate: 3/10 episodes (30 %)"]


@pytest.mark.parametrize(("secs", "text"), [(0, "0 s"), (59.4, "59 s"), (61, "1 min 1 s"), (3600 * 26 + 125, "26 h 02 min")])
def test_durations(secs, text):
    assert duration(secs) == text


def test_the_cli_prints_the_line_on_stderr_and_quiet_silences_it(capsys, tmp_path, two_bench):
    mdir, root = two_bench
    table = write_table(tmp_path / "t.yaml", REFERENCE_TABLE)
    argv = ["ablate", str(table), "--manifest-dir", str(mdir), "--datasets-root", str(root), "--episodes", "2",
            "--jobs", "1", "--bootstrap", "20", "--no-examples"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "ablate: 0/2 episodes (0 %), 0.00 episodes/s, ETA unknown, 0 s elapsed [local, 1 process]"
    assert err[-1].startswith("ablate: 2/2 episodes (100 %), ") and " episodes/s, ETA 0 s, " in err[-1]
    assert main([*argv, "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_which_ray_errors_lose_a_unit_with_its_node():
    ray = pytest.importorskip("ray")
    from evaltool.ablate.executors import _lost_on

    node = "27a4d280603caeaad84f7f567df97da2b4fc4a38d5695c22d866ba54"
    died = ray.exceptions.NodeDiedError(f"Task failed because the node it was running on is dead or unavailable. "
                                        f"Node IP: 127.0.0.1, node ID: {node}. This can happen if ...")
    assert _lost_on(ray, died) == node
    assert _lost_on(ray, ray.exceptions.WorkerCrashedError()) == ""  # lost, on a node it does not name
    assert _lost_on(ray, ray.exceptions.RayTaskError("f", "Traceback ...", ValueError("bug"))) is None  # not retried


def test_the_session_end_names_the_nodes_the_dead_node_and_the_retries():
    from evaltool.ablate.summary import ray_lines

    a, b = "a" * 56, "b" * 56
    report = {"executor": "ray", "address": "h:1", "dead_nodes": [b],
              "nodes": {a: {"ip": "h", "cpus": 1, "units": 5, "episodes": 9}, b: {"ip": "h", "cpus": 1, "units": 1, "episodes": 3}},
              "retries": [{"unit": 2, "scene": "s", "attempt": 1, "node": b, "error": "NodeDiedError", "runs": ["r"],
                           "episodes": ["1", "2"]}]}
    assert ray_lines(report) == [
        "ray: 2 of 2 nodes ran units: aaaaaaaa 5 units, 9 episodes; bbbbbbbb 1 units, 3 episodes",
        "ray: 1 units lost with their node or worker and run again (dead nodes: bbbbbbbb); each episode's row is "
        "written once, when its unit ends"]
    assert ray_lines({"executor": "local", "jobs": 2}) == []
