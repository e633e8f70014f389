"""Executors: where the work units run. Each yields :class:`~evaltool.ablate.work.EpisodeDone` results
in the parent as they arrive; only the parent writes run folders.

- ``local``: ``jobs`` worker processes (``spawn``), a unit queue and a result queue; each episode's
  result comes back as soon as it ends. ``jobs=1`` runs in the calling process.
- ``ray``: the same units as Ray tasks (``ray.init()`` starts a local instance, ``address`` joins a
  cluster); a unit's results come back when the unit ends. Install with ``pip install evaltool[ray]``.
"""

from __future__ import annotations

import queue
import socket
import traceback
from collections.abc import Iterator

from evaltool.ablate.work import EpisodeDone, RunWork, Unit, Worker, run_unit_list
from evaltool.errors import ConfigError, SimulationError
from evaltool.registry import Registry

EXECUTORS: Registry = Registry("executor")


def _process_main(session: str, runs: dict[str, RunWork], tasks, results, workers: int = 1) -> None:
    """A local worker process: run units from ``tasks`` until ``None``, results to ``results``; ray
    casting on its share of the cores (one of ``workers``) unless $EVALTOOL_CAST_THREADS is set."""
    import os

    from evaltool.runs.allocator import keep_freed_memory
    from evaltool.sim.raycast import default_threads

    default_threads(os.environ, workers)
    keep_freed_memory()
    try:
        worker = Worker(runs)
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


@EXECUTORS.register("local")
def run_local(session: str, runs: dict[str, RunWork], units: list[Unit], *, jobs: int, address: str | None = None
              ) -> Iterator[EpisodeDone]:
    if address:
        raise ConfigError("--address is for --executor ray")
    if jobs <= 1 or len(units) <= 1:
        worker = Worker(runs)
        for unit in units:
            yield from worker.run_unit(unit)
        return
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    tasks, results = ctx.Queue(), ctx.Queue()
    for unit in units:
        tasks.put(unit)
    n = min(jobs, len(units))
    for _ in range(n):
        tasks.put(None)
    procs = [ctx.Process(target=_process_main, args=(session, runs, tasks, results, n), daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    left = len(units)
    try:
        while left:
            try:
                kind, payload = results.get(timeout=2.0)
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
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        tasks.close()
        results.close()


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


def _ray_unit(session: str, runs: dict[str, RunWork], unit: Unit) -> list[EpisodeDone]:
    """A Ray task (one CPU): the unit's results, ray casting on one thread unless $EVALTOOL_CAST_THREADS is set."""
    import os

    from evaltool.runs.allocator import keep_freed_memory
    from evaltool.sim.raycast import default_threads

    default_threads(os.environ, os.cpu_count() or 1)  # one CPU per task: one of as many workers as cores
    keep_freed_memory()
    return run_unit_list(session, runs, unit)


@EXECUTORS.register("ray")
def run_ray(session: str, runs: dict[str, RunWork], units: list[Unit], *, jobs: int, address: str | None = None
            ) -> Iterator[EpisodeDone]:
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'evaltool[ray]'") from None
    if address:
        _check_address(address)
    started_here = not ray.is_initialized()
    if started_here:
        kwargs = {"address": address} if address else {"num_cpus": max(1, jobs)}
        try:
            ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"Ray did not start{' at ' + address if address else ''}: {str(exc).splitlines()[0]}") from None
    try:
        task = ray.remote(num_cpus=1)(_ray_unit)
        runs_ref = ray.put(runs)
        pending = [task.remote(session, runs_ref, u) for u in units]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield from ray.get(ready[0])
    finally:
        if started_here:
            ray.shutdown()
