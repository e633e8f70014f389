"""`--executor ray --address` against a real two-node cluster started with `ray start` on this machine:
units run on both nodes with the local executor's rows, and a worker node killed mid-run loses nothing."""

from __future__ import annotations

import json
import threading
import time

import pytest

from evaltool.ablate.runner import AblateOptions, run_ablations
from tests.ablate.conftest import write_table
from tests.ablate.ray_cluster import RayCluster

pytestmark = pytest.mark.slow


@pytest.fixture
def cluster():
    """A head node and one worker node (one CPU each), stopped however the test ends."""
    pytest.importorskip("ray")
    c = RayCluster()
    try:
        c.start()
        c.add_node()
        yield c
    finally:
        c.stop()


def _options(two_bench, out, **kw):
    mdir, root = two_bench
    return AblateOptions(out=str(out), manifest_dir=str(mdir), datasets_root=str(root), progress=False, n_boot=50,
                         episodes=None, examples=False, **kw)


def _rows(res) -> dict[str, list[str]]:
    """Each run's per-episode rows (lines, in split order), by run key; every row written once."""
    rows = {}
    for key, st in res.runs.items():
        lines = (st.out / "per_episode.jsonl").read_text().splitlines()
        ids = [json.loads(line)["episode_id"] for line in lines]
        assert len(ids) == len(set(ids)) == len(st.episodes)  # nothing lost, nothing twice
        rows[key] = [_no_timing(line) for line in lines]
    return rows


def _no_timing(line: str) -> str:
    row = json.loads(line)
    row.pop("seconds", None)  # wall seconds differ between any two runs
    return json.dumps(row, sort_keys=True)


@pytest.fixture(scope="module")
def local_rows(two_bench, tmp_path_factory):
    table = write_table(tmp_path_factory.mktemp("local") / "t.yaml")
    res = run_ablations([table], _options(two_bench, table.parent / "out", jobs=1, reports=False))
    return table, _rows(res), {key: json.loads((st.out / "predictions.json").read_text()) for key, st in res.runs.items()}


def test_a_two_node_cluster_runs_units_on_both_nodes_with_the_local_rows(cluster, local_rows, two_bench, tmp_path):
    table, local, predictions = local_rows
    res = run_ablations([table], _options(two_bench, tmp_path / "ray", executor="ray", address=cluster.address, jobs=1))
    assert _rows(res) == local
    assert {key: json.loads((st.out / "predictions.json").read_text()) for key, st in res.runs.items()} == predictions
    report = res.executor_report
    assert report["address"] == cluster.address and report["retries"] == [] and report["dead_nodes"] == []
    nodes = report["nodes"]
    assert len(nodes) == 2 and all(n["cpus"] == 1 and n["units"] >= 1 for n in nodes.values())  # both nodes ran units
    assert sum(n["episodes"] for n in nodes.values()) == res.episodes_run == 12  # 2 distinct runs x 6 episodes
    session = json.loads((tmp_path / "ray" / "ablate.json").read_text())
    assert session["executor"] == report and session["timing"]["executor"] == "ray"
    manifest = json.loads((next(iter(res.runs.values())).out / "manifest.json").read_text())
    assert manifest["executor"] == {"name": "ray", "address": cluster.address, "dead_nodes": [], "retries": []}


def test_a_worker_node_killed_mid_run_loses_nothing_and_the_session_says_so(cluster, local_rows, two_bench, tmp_path):
    """The worker node is killed (its raylet and workers, SIGKILL) while it runs a unit: that unit runs
    again on the head, the rows equal the local executor's, and ablate.json and the manifests name the
    dead node and the retried units."""
    table, local, _ = local_rows
    worker = cluster.nodes[1]
    killed = threading.Event()

    def kill_when_busy():
        end = time.monotonic() + 110
        while time.monotonic() < end and worker.poll() is None:
            if cluster.busy(worker):
                cluster.kill(worker)
                killed.set()
                return
            time.sleep(0.05)

    watcher = threading.Thread(target=kill_when_busy, daemon=True)
    watcher.start()
    try:
        res = run_ablations([table], _options(two_bench, tmp_path / "ray", executor="ray", address=cluster.address, jobs=1))
    finally:
        watcher.join(timeout=120)
    assert killed.is_set()
    assert _rows(res) == local and res.episodes_run == 12
    report = res.executor_report
    (dead,) = report["dead_nodes"]
    assert dead in report["nodes"] and report["retries"]
    assert all(r["node"] == dead and r["error"] == "NodeDiedError" and r["attempt"] == 1 for r in report["retries"])
    survivor = next(node for node in report["nodes"] if node != dead)
    retried = sum(len(r["episodes"]) for r in report["retries"])
    assert report["nodes"][survivor]["episodes"] >= retried  # the lost units' episodes ran on the live node
    assert sum(n["episodes"] for n in report["nodes"].values()) == 12
    session = json.loads((tmp_path / "ray" / "ablate.json").read_text())
    assert session["executor"]["dead_nodes"] == [dead] and session["executor"]["retries"] == report["retries"]
    for st in res.runs.values():
        manifest = json.loads((st.out / "manifest.json").read_text())
        assert manifest["status"] == "complete" and manifest["executor"]["dead_nodes"] == [dead]
        assert manifest["executor"]["retries"] == [r for r in report["retries"] if st.key[:12] in r["runs"]]
