"""Executors: where the work units run. An executor is made with ``(jobs=, address=)`` before the
session is planned, ``run(session, runs, units)`` yields :class:`~evaltool.ablate.work.EpisodeDone`
results in the parent as they arrive (only the parent writes run folders), ``close()`` ends it.

- ``local``: ``jobs`` worker processes (``spawn``), started as the executor is made so that their
  imports overlap the parent's planning; a unit queue and a result queue; each episode's result comes
  back as soon as it ends. ``jobs=1`` runs in the calling process.
- ``ray``: the same units as Ray tasks spread over the nodes (``ray.init()`` starts a local instance,
  ``address`` joins a cluster); a unit's results come back when the unit ends, and a unit whose node
  dies runs again on another. Install with ``pip install 'vln-evaltool[ray]'``.

Besides: ``workers(jobs)`` (how many units run at once; sizes the units), ``describe()`` (for the
progress line), ``about(run_key)`` (what a run's manifest says of where its episodes ran) and
``session_report()`` (what ``ablate.json`` says).
"""

from __future__ import annotations

import queue
import re
import socket
import traceback
from collections.abc import Iterator

from evaltool.ablate.work import EpisodeDone, RunWork, Unit, Worker, run_unit_list
from evaltool.errors import ConfigError, SimulationError
from evaltool.registry import Registry
from evaltool.sim.raycast import import_open3d

EXECUTORS: Registry = Registry("executor")


def _warm_up() -> None:
    """What every unit needs imported (the loop, the scoring, open3d): done while the parent plans. The
    loop and the scoring come with this module (:mod:`evaltool.ablate.work` imports them); open3d here."""
    import_open3d()


def _process_main(start, tasks, results) -> None:
    """A local worker process: import what units need, then wait on ``start`` for the work's
    ``(runs, workers)`` (EOF or ``None``: no work, exit); run units from ``tasks`` until ``None``,
    results to ``results``; ray casting on its share of the cores (one of ``workers``) unless the
    session's speed settings say otherwise (:class:`~evaltool.ablate.work.Worker`)."""
    try:
        _warm_up()
        try:
            message = start.recv()
        except EOFError:
            return
        if message is None:
            return
        runs, workers = message
        worker = Worker(runs, workers)
        while True:
            unit = tasks.get()
            if unit is None:
                return
            for done in worker.run_unit(unit):
                results.put(("episode", done))
            results.put(("unit", unit.index))
    except KeyboardInterrupt:
        return
    except BaseException:  # noqa: BLE001  (reported to the parent, which stops the run)
        results.put(("fatal", traceback.format_exc()))


class _Executor:
    """What the runner uses of an executor: ``run(session, runs, units)``, ``workers(jobs)``,
    ``describe()``, ``about(run_key)``, ``close()``, and ``with``."""

    name = ""

    def workers(self, jobs: int) -> int:
        """How many units run at once (``jobs`` unless the executor knows better)."""
        return jobs

    def describe(self) -> str:
        """Where the work runs, in a few words."""
        return self.name

    def about(self, run_key: str) -> dict:
        """What a run's manifest records of the executor."""
        return {"name": self.name}

    def session_report(self) -> dict:
        """What the session file (``ablate.json``) records of the executor."""
        return {"executor": self.name}

    def close(self) -> None:
        """End what the executor holds (nothing, unless a subclass says so)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@EXECUTORS.register("local")
class LocalExecutor(_Executor):
    """``jobs`` worker processes (``spawn``), started when the executor is made: they import the loop
    and open3d (about a second each) while the parent plans the session. ``jobs=1`` runs the units in
    the calling process, as does a session of one unit. Use as a context manager (or :meth:`close`)."""

    name = "local"

    def __init__(self, *, jobs: int, address: str | None = None):
        if address:
            raise ConfigError("--address is for --executor ray")
        self._procs: list = []
        self._starts: list = []
        if jobs > 1:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            self._tasks, self._results = ctx.Queue(), ctx.Queue()
            for _ in range(jobs):
                receive, send = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_process_main, args=(receive, self._tasks, self._results), daemon=True)
                p.start()
                receive.close()
                self._procs.append(p)
                self._starts.append(send)
        self.jobs = jobs

    def describe(self) -> str:
        return f"local, {self.jobs} process{'es' if self.jobs > 1 else ''}"

    def about(self, run_key: str) -> dict:
        return {"name": self.name, "jobs": self.jobs}

    def session_report(self) -> dict:
        return {"executor": self.name, "jobs": self.jobs}

    def run(self, session: str, runs: dict[str, RunWork], units: list[Unit]) -> Iterator[EpisodeDone]:
        """Each episode's result as it ends (in the parent)."""
        if not self._procs or len(units) <= 1:
            worker = Worker(runs)
            for unit in units:
                yield from worker.run_unit(unit)
            return
        n = min(len(self._procs), len(units))
        for i, start in enumerate(self._starts):
            start.send((runs, n) if i < n else None)
        for unit in units:
            self._tasks.put(unit)
        for _ in range(n):
            self._tasks.put(None)
        procs, left = self._procs[:n], len(units)
        while left:
            try:
                kind, payload = self._results.get(timeout=2.0)
            except queue.Empty:
                dead = [p for p in procs if not p.is_alive() and p.exitcode not in (0, None)]
                if dead:
                    raise SimulationError(f"a worker process died (exit code {dead[0].exitcode}); finished episodes are "
                                          "kept, rerun the same command to resume") from None
                continue
            if kind == "episode":
                yield payload
            elif kind == "unit":
                left -= 1
            else:
                raise SimulationError(f"a worker failed outside any episode:\n{payload}")

    def close(self) -> None:
        """Stop the workers (those never given work exit on the closed pipe; the others are ended, and
        killed when they do not end): after an interrupt no worker is left behind."""
        for start in self._starts:
            start.close()
        for p in self._procs:
            if p.is_alive():
                p.terminate()
        for p in self._procs:
            p.join(timeout=5)
            if p.exitcode is None:  # still running (SIGTERM ignored or blocked): no orphan survives the parent
                p.kill()
                p.join(timeout=5)
        if self._procs:
            for q in (self._tasks, self._results):
                q.cancel_join_thread()  # units no worker will read must not hold the parent's exit
                q.close()
        self._procs, self._starts = [], []


def _check_address(address: str) -> None:
    """One clear line when a Ray address does not answer (instead of Ray's long retries)."""
    if address in ("auto", "local"):
        return
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not port.isdigit():
        raise ConfigError(f"--address {address!r}: expected HOST:PORT (or ray://HOST:PORT, auto)")
    port_n = int(port)
    try:
        with socket.create_connection((host or "127.0.0.1", port_n), timeout=3.0):
            pass
    except OSError as exc:
        raise ConfigError(f"the Ray address {address} does not answer ({exc.strerror or exc}): start a cluster there "
                          "(`ray start --head`) or drop --address to start a local instance") from None


def _ray_unit(session: str, runs: dict[str, RunWork], unit: Unit) -> tuple[str, list[EpisodeDone]]:
    """A Ray task (one CPU): (the id of the node it ran on, the unit's results), ray casting on one
    thread unless the session's speed settings say otherwise."""
    import os

    import ray

    # one CPU per task: one of as many workers as cores
    return ray.get_runtime_context().get_node_id(), run_unit_list(session, runs, unit, os.cpu_count() or 1)


#: how many times one unit is started again after its node or worker process died
RAY_RETRIES = 3
_NODE_ID = re.compile(r"node ID: ([0-9a-f]{16,})")


def _lost_on(ray, exc: BaseException) -> str | None:
    """For a Ray error that lost a unit with its node or worker process: the node id the error names
    (``""`` when it names none); ``None`` for any other error (the task's own failure: not retried)."""
    lost = (ray.exceptions.NodeDiedError, ray.exceptions.WorkerCrashedError, ray.exceptions.LocalRayletDiedError,
            ray.exceptions.ObjectLostError)
    if not isinstance(exc, lost):
        return None
    found = _NODE_ID.search(str(exc))
    return found.group(1) if found else ""


@EXECUTORS.register("ray")
class RayExecutor(_Executor):
    """The units as Ray tasks of one CPU, spread over the cluster's nodes. ``address``, when given, must
    answer as the executor is made; ``ray.init()`` (a local instance of ``jobs`` CPUs, or ``address``)
    when :meth:`workers` or :meth:`run` is first called, not before: a resumed session with nothing
    to run starts no Ray. A unit whose node or worker process dies is started again on a live node
    (at most :data:`RAY_RETRIES` times); its episodes come back only when it ends, so none is lost or
    written twice. :attr:`report` says which nodes ran how many units and episodes, which nodes died
    and which units were retried. :meth:`close` shuts down the Ray it started."""

    name = "ray"

    def __init__(self, *, jobs: int, address: str | None = None):
        if address:
            _check_address(address)  # before any work: a cluster that does not answer is one line
        self.jobs, self.address = jobs, address
        self._started = False
        self.report: dict = {"executor": "ray", "address": address, "nodes": {}, "dead_nodes": [], "retries": []}

    def _ray(self):
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor ray needs Ray: pip install 'vln-evaltool[ray]'") from None
        if not ray.is_initialized():
            kwargs = {"address": self.address} if self.address else {"num_cpus": max(1, self.jobs)}
            try:
                ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = " at " + self.address if self.address else ""
                raise ConfigError(f"Ray did not start{where}: {str(exc).splitlines()[0]}") from None
            self._started = True
        nodes = self.report["nodes"]
        for n in ray.nodes():
            if n.get("Alive") and n["NodeID"] not in nodes:
                nodes[n["NodeID"]] = {"ip": n.get("NodeManagerAddress"), "cpus": int(n.get("Resources", {}).get("CPU", 0)),
                                      "units": 0, "episodes": 0}
        return ray

    def workers(self, jobs: int) -> int:
        """The cluster's CPUs (at least ``jobs``): as many units run at once."""
        self._ray()
        return max(jobs, sum(n["cpus"] for n in self.report["nodes"].values()))

    def describe(self) -> str:
        nodes = self.report["nodes"]
        cpus = sum(n["cpus"] for n in nodes.values())
        where = f" at {self.address}" if self.address else " (local instance)"
        return f"ray{where}: {len(nodes)} node{'s' if len(nodes) != 1 else ''}, {cpus} CPUs"

    def about(self, run_key: str) -> dict:
        """The address, the dead nodes and the retried units that held episodes of ``run_key``."""
        retried = [r for r in self.report["retries"] if run_key[:12] in r["runs"]]
        return {"name": self.name, "address": self.address, "dead_nodes": self.report["dead_nodes"], "retries": retried}

    def session_report(self) -> dict:
        return self.report

    def _lost(self, ray, unit: Unit, node: str, exc: BaseException, attempt: int) -> None:
        if node and node not in self.report["dead_nodes"] and isinstance(exc, ray.exceptions.NodeDiedError):
            self.report["dead_nodes"].append(node)
        self.report["retries"].append({
            "unit": unit.index, "scene": unit.scene_id, "attempt": attempt, "node": node or None,
            "error": type(exc).__name__, "runs": sorted({key[:12] for key, _ in unit.items}),
            "episodes": [str(ep.episode_id) for _, ep in unit.items]})

    def run(self, session: str, runs: dict[str, RunWork], units: list[Unit]) -> Iterator[EpisodeDone]:
        """Each unit's results when it ends (in the parent); units lost with a node run again."""
        if not units:
            return
        ray = self._ray()
        task = ray.remote(num_cpus=1, max_retries=0, scheduling_strategy="SPREAD")(_ray_unit)
        runs_ref = ray.put(runs)
        pending = {task.remote(session, runs_ref, u): u for u in units}
        attempts: dict[int, int] = {}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            unit = pending.pop(ready[0])
            try:
                node, done = ray.get(ready[0])
            except ray.exceptions.RayError as exc:
                node = _lost_on(ray, exc)
                if node is None:
                    raise
                attempts[unit.index] = attempts.get(unit.index, 0) + 1
                self._lost(ray, unit, node, exc, attempts[unit.index])
                if attempts[unit.index] > RAY_RETRIES:
                    raise SimulationError(f"Ray lost the unit of scene {unit.scene_id} {attempts[unit.index]} times "
                                          f"({type(exc).__name__}); finished episodes are kept, rerun the same command "
                                          "to resume") from None
                pending[task.remote(session, runs_ref, unit)] = unit
                continue
            ran = self.report["nodes"].setdefault(node, {"ip": None, "cpus": 0, "units": 0, "episodes": 0})
            ran["units"] += 1
            ran["episodes"] += len(done)
            yield from done

    def close(self) -> None:
        """Shut down the Ray this executor started (nothing when it started none)."""
        if self._started:
            import ray

            ray.shutdown()
            self._started = False
