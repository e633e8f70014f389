"""A real Ray cluster on this machine, as users start one: a head node and worker nodes, each a
`ray start --block` process (its own process group, one CPU, a temp dir of the cluster's own)."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STARTED = "Ray runtime started"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kill_if(pid: int, cmd: str) -> None:
    """SIGKILL to ``pid`` if it still runs ``cmd`` (the process seen, not another that took its id)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            if f.read().decode(errors="replace") == cmd:
                os.kill(pid, signal.SIGKILL)
    except (OSError, ProcessLookupError):
        pass


class RayCluster:
    """``start()`` the head, ``add_node()`` workers, ``stop()`` every node (SIGTERM to its process
    group, SIGKILL to what is left) and remove the temp dir; ``busy(node)``: whether a worker process
    of ``node`` is running a task now."""

    def __init__(self):
        # a short path: Ray's socket names under it must stay under the 107-byte limit
        self.tmp = Path(tempfile.mkdtemp(prefix="evt-ray-", dir="/tmp"))
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.nodes: list[subprocess.Popen] = []
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
                        RAY_USAGE_STATS_ENABLED="0")

    def _start(self, *args: str) -> subprocess.Popen:
        log = self.tmp / f"node{len(self.nodes)}.log"
        ray = str(Path(sys.executable).parent / "ray")
        with open(log, "w") as f:
            p = subprocess.Popen([ray, "start", "--num-cpus=1", "--node-ip-address=127.0.0.1", f"--temp-dir={self.tmp}",
                                  "--disable-usage-stats", "--block", *args],
                                 stdout=f, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        self.nodes.append(p)
        end = time.monotonic() + 90
        while STARTED not in log.read_text():
            if p.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"ray start {' '.join(args)} did not start:\n{log.read_text()[-3000:]}")
            time.sleep(0.2)
        return p

    def start(self) -> RayCluster:
        self._start("--head", f"--port={self.port}", "--include-dashboard=false")
        return self

    def add_node(self) -> subprocess.Popen:
        return self._start(f"--address={self.address}")

    @staticmethod
    def processes(node: subprocess.Popen) -> dict[int, str]:
        """The node's processes (pid -> command line): its `ray start` and every descendant (Ray's
        workers run in process groups of their own, under the node's raylet)."""
        parent, cmd = {}, {}
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{pid}/stat") as f:
                    parent[int(pid)] = int(f.read().rsplit(")", 1)[1].split()[1])
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    cmd[int(pid)] = f.read().decode(errors="replace")
            except (OSError, IndexError, ValueError):
                continue
        found = {node.pid}
        while True:
            more = {pid for pid, ppid in parent.items() if ppid in found and pid not in found}
            if not more:
                return {pid: cmd.get(pid, "") for pid in found}
            found |= more

    @classmethod
    def cpu_seconds(cls, node: subprocess.Popen) -> float:
        """The CPU seconds the node's processes have used (their own and their waited-for children's)."""
        total = 0
        for pid in cls.processes(node):
            try:
                with open(f"/proc/{pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                total += sum(int(v) for v in fields[11:15])  # utime stime cutime cstime
            except (OSError, ValueError):
                continue
        return total / os.sysconf("SC_CLK_TCK")

    @classmethod
    def busy(cls, node: subprocess.Popen, task: str = "_ray_unit") -> bool:
        """Whether a worker of ``node`` runs ``task`` now (Ray names a worker ``ray::TASK`` while it runs it)."""
        return any(c.startswith(f"ray::{task}") for c in cls.processes(node).values())

    @classmethod
    def kill(cls, node: subprocess.Popen) -> None:
        """SIGKILL to every process of the node (its raylet, its workers) at once: the node dies."""
        for pid, cmd in cls.processes(node).items():
            _kill_if(pid, cmd)
        node.wait(timeout=30)

    def stop(self) -> None:
        """SIGTERM to each node's process group, then SIGKILL to whatever of the nodes' processes is left
        (gcs_server and raylet can outlast SIGTERM; workers have groups of their own); the temp dir goes."""
        left = {pid: cmd for p in self.nodes if p.poll() is None for pid, cmd in self.processes(p).items()}
        for p in reversed(self.nodes):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        end = time.monotonic() + 10
        for p in reversed(self.nodes):
            try:
                p.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for pid, cmd in left.items():
            _kill_if(pid, cmd)
        for p in self.nodes:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)
        shutil.rmtree(self.tmp, ignore_errors=True)
