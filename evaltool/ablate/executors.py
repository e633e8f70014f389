"""Executors: where the work units run. An executor is made with ``(jobs=, address=)`` before the
session is planned, ``run(session, runs, units)`` yields :class:`~evaltool.ablate.work.EpisodeDone`
results in the parent as they arrive (only the parent writes run folders), ``close()`` ends it.

- ``local``: ``jobs`` worker processes (``spawn``), started as the executor is made so that their
  imports overlap the parent's planning; a unit queue and a result queue; each episode's result comes
  back as soon as it ends. ``jobs=1`` runs in the calling process.
- ``ray``: the same units as Ray tasks (``ray.init()`` starts a local instance, ``address`` joins a
  cluster); a unit's results come back when the unit ends. Install with ``pip install 'vln-evaltool[ray]'``.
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


def _warm_up() -> None:
    """What every unit needs imported (the loop, the scoring, open3d): done while the parent plans."""
    import evaltool.runs.runner  # noqa: F401
    import evaltool.scoring  # noqa: F401
    from evaltool.sim.raycast import import_open3d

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
    """What the runner uses of an executor: ``run(session, runs, units)``, ``close()``, and ``with``."""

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


def _ray_unit(session: str, runs: dict[str, RunWork], unit: Unit) -> list[EpisodeDone]:
    """A Ray task (one CPU): the unit's results, ray casting on one thread unless the session's speed
    settings say otherwise."""
    import os

    return run_unit_list(session, runs, unit, os.cpu_count() or 1)  # one CPU per task: one of as many workers as cores


@EXECUTORS.register("ray")
class RayExecutor(_Executor):
    """The units as Ray tasks: ``address``, when given, must answer as the executor is made; ``ray.init()``
    (a local instance of ``jobs`` CPUs, or ``address``) when
    :meth:`run` is first given work, not before: a resumed session with nothing to run starts no Ray.
    Nothing is held between sessions (:meth:`run` shuts down the Ray it started)."""

    def __init__(self, *, jobs: int, address: str | None = None):
        if address:
            _check_address(address)  # before any work: a cluster that does not answer is one line
        self.jobs, self.address = jobs, address

    def run(self, session: str, runs: dict[str, RunWork], units: list[Unit]) -> Iterator[EpisodeDone]:
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor ray needs Ray: pip install 'vln-evaltool[ray]'") from None
        started_here = not ray.is_initialized()
        if started_here:
            kwargs = {"address": self.address} if self.address else {"num_cpus": max(1, self.jobs)}
            try:
                ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = " at " + self.address if self.address else ""
                raise ConfigError(f"Ray did not start{where}: {str(exc).splitlines()[0]}") from None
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
