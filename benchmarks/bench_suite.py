"""Episodes per core-second of the ablation suite's mix, and the suite's wall time on N cores from it.

The suite (every packaged table, what `make ablations` runs) runs each distinct run once on the same
episodes per split, so its mix is every distinct run's first ``SUITE_EPISODES`` episodes (4 unless
set, the quick suite's; larger is closer to a whole split's mix): each table's rows weighted as the
suite runs them. They run here on one core: ``--jobs 1`` in this process with one ray-casting thread
(``EVALTOOL_CAST_THREADS=1``, as each Ray task and each pool worker on a machine of as many workers
as cores), the frame cache on (an episode's runs run together, as in the suite's units).

Printed: the episodes, the distinct runs per split, the session's CPU seconds and wall;
**episodes per core-second**: the episodes over the session's CPU seconds (planning, split and scene
loads included), which other work on a shared machine does not inflate as it does the wall; and the
estimated wall time of the paper-resolution suite (``PAPER_EPISODES`` = 1,200 episodes per split of
every distinct run) on 16 and 64 cores: episodes / (rate x cores), every core busy to the end (the
last units are single episodes).

``--cluster``: also start a two-node Ray cluster on this machine (`ray start`, one CPU per node, the
head and one worker, as tests/ablate/test_ray_cluster.py does), run the same mix on it
(``--executor ray --address``), and print its CPU seconds (the driver and every process of both
nodes) and wall beside the predictions: episodes / rate, and that over 2 cores.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("EVALTOOL_CAST_THREADS", "1")  # before evaltool is imported: one core

SUITE_EPISODES = int(os.environ.get("SUITE_EPISODES", "4"))
#: the paper-resolution suite: Val-Unseen episodes per split of every distinct run
PAPER_EPISODES = 1200
CORES = (16, 64)


def _tables() -> list[str]:
    from evaltool.ablate.suite import packaged_tables

    return [str(path) for path, _ in packaged_tables().values()]


def _run(out: Path, **kw):
    from evaltool.ablate.runner import AblateOptions, run_ablations

    options = AblateOptions(out=str(out), episodes=SUITE_EPISODES, progress=False, reports=False, examples=False, **kw)
    return run_ablations(_tables(), options)


def _episode_seconds(result) -> float:
    import json

    total = 0.0
    for st in result.runs.values():
        for line in (st.out / "per_episode.jsonl").read_text().splitlines():
            total += float(json.loads(line).get("seconds") or 0.0)
    return total


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def duration(seconds: float) -> str:
    from evaltool.ablate.progress import duration as fmt

    return fmt(seconds)


def measure(tmp: Path) -> dict:
    """The suite's mix on one core: episodes, runs per split, seconds; episodes per core-second."""
    from evaltool.datasets.builder import build_datasets

    build_datasets()  # the default splits, built (or found in the cache) before anything is timed
    cpu0, t0 = _cpu(), time.perf_counter()
    res = _run(tmp / "one-core", jobs=1)
    wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    in_episodes = _episode_seconds(res)
    splits: dict[str, int] = {}
    for st in res.runs.values():
        key = f"{st.spec.config.benchmark}/{st.spec.config.split}"
        splits[key] = splits.get(key, 0) + 1
    rate = res.episodes_run / cpu
    print(f"suite mix: {len(res.tables)} tables, {len(res.runs)} distinct runs ("
          + ", ".join(f"{k} {n}" for k, n in sorted(splits.items())) + f"), {SUITE_EPISODES} episodes per split: "
          f"{res.episodes_run} episodes")
    print(f"one core (--jobs 1, EVALTOOL_CAST_THREADS={os.environ['EVALTOOL_CAST_THREADS']}): {cpu:.1f} CPU s, "
          f"{wall:.1f} s wall ({in_episodes:.1f} s in episodes; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores)")
    print(f"episodes per core-second: {rate:.4f} ({1 / rate:.2f} core-seconds per episode: the session's CPU seconds, "
          f"planning and scene loads included; {res.episodes_run / wall:.4f} per wall second here)")
    paper = len(res.runs) * PAPER_EPISODES
    for n in CORES:
        est = paper / (rate * n)
        print(f"paper-resolution suite ({len(res.runs)} runs x {PAPER_EPISODES} episodes = {paper:,} episodes) on {n} "
              f"cores: {duration(est)} (estimated, every core busy)")
    return {"rate": rate, "episodes": res.episodes_run}


def check_cluster(tmp: Path, measured: dict) -> None:
    """The same mix on a two-node cluster here: measured wall beside the prediction for 2 cores."""
    from tests.ablate.ray_cluster import RayCluster

    cluster = RayCluster()
    try:
        cluster.start()
        cluster.add_node()
        cpu0, node0 = _cpu(), sum(map(cluster.cpu_seconds, cluster.nodes))
        t0 = time.perf_counter()
        res = _run(tmp / "cluster", jobs=2, executor="ray", address=cluster.address)
        wall = time.perf_counter() - t0
        cpu = _cpu() - cpu0 + sum(map(cluster.cpu_seconds, cluster.nodes)) - node0
    finally:
        cluster.stop()
    nodes = res.executor_report["nodes"]
    per_node = ", ".join(f"{node[:8]} {n['units']} units" for node, n in nodes.items())
    predicted_cpu = res.episodes_run / measured["rate"]
    print(f"two-node Ray cluster here (1 CPU each; {per_node}): {res.episodes_run} episodes, {cpu:.1f} CPU s "
          f"(the driver and every process of both nodes) against {predicted_cpu:.1f} predicted (ratio "
          f"{cpu / predicted_cpu:.2f}); wall {wall:.1f} s against {predicted_cpu / 2:.1f} s predicted on 2 free cores "
          f"(ratio {wall / (predicted_cpu / 2):.2f}); it had {cpu / wall:.2f} cores on average "
          f"(load average {os.getloadavg()[0]:.2f})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cluster", action="store_true", help="also check the prediction on a two-node Ray cluster here")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-suite-") as tmp:
        measured = measure(Path(tmp))
        if args.cluster:
            check_cluster(Path(tmp), measured)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
