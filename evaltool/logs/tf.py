"""A tf buffer: transforms between frames over time, chained lookups with interpolation.

Edges are ``parent -> child`` samples (``T_parent_child``); static edges hold for all time. A lookup
``T_target_source`` walks the frame tree (either edge direction), interpolating each dynamic edge at the
query times (linear translation, slerp rotation). Times outside an edge's samples by more than the
tolerance are an error naming the frames and the time.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from evaltool.errors import LogError
from evaltool.logs.transforms import make_T, quat_to_matrix, slerp


@dataclass
class _Edge:
    static: bool
    times: list[int] = field(default_factory=list)
    trans: list[tuple[float, float, float]] = field(default_factory=list)
    quats: list[tuple[float, float, float, float]] = field(default_factory=list)
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def finalize(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.arrays is None:
            t = np.asarray(self.times, dtype=np.int64)
            order = np.argsort(t, kind="stable")
            self.arrays = (t[order], np.asarray(self.trans, float)[order], np.asarray(self.quats, float)[order])
        return self.arrays


class TfBuffer:
    """Frame tree of one log. ``path`` names the source in errors."""

    def __init__(self, path: str | Path | None = None):
        self.path = path
        self._edges: dict[tuple[str, str], _Edge] = {}

    def add(self, parent: str, child: str, t_ns: int, translation, quat, static: bool = False) -> None:
        parent, child = parent.lstrip("/"), child.lstrip("/")
        edge = self._edges.get((parent, child))
        if edge is None:
            edge = self._edges[(parent, child)] = _Edge(static=static)
        edge.static = edge.static or static
        edge.times.append(int(t_ns))
        edge.trans.append(tuple(float(v) for v in translation))
        edge.quats.append(tuple(float(v) for v in quat))
        edge.arrays = None

    def add_tf_message(self, msg, static: bool = False) -> None:
        """All transforms of a ``tf2_msgs/TFMessage``."""
        for tr in msg.transforms:
            s = tr.header.stamp
            t, r = tr.transform.translation, tr.transform.rotation
            self.add(
                tr.header.frame_id, tr.child_frame_id, int(s.sec) * 1_000_000_000 + int(s.nanosec),
                (t.x, t.y, t.z), (r.x, r.y, r.z, r.w), static,
            )  # fmt: skip

    @property
    def frames(self) -> set[str]:
        return {f for edge in self._edges for f in edge}

    def edge_times(self, parent: str, child: str) -> np.ndarray:
        return self._edges[(parent, child)].finalize()[0]

    def parent_of(self, child: str) -> str | None:
        for p, c in self._edges:
            if c == child:
                return p
        return None

    def chain(self, target: str, source: str) -> list[tuple[str, str, bool]]:
        """Edges from ``target`` to ``source``: ``(parent, child, forward)``; LogError if not connected."""
        target, source = target.lstrip("/"), source.lstrip("/")
        frames = self.frames
        for f in (target, source):
            if f not in frames:
                known = ", ".join(sorted(frames)) or "none"
                raise LogError(f"tf: frame {f!r} never appears (frames: {known})", path=self.path)
        adj: dict[str, list[tuple[str, tuple[str, str, bool]]]] = {}
        for p, c in self._edges:
            adj.setdefault(p, []).append((c, (p, c, True)))
            adj.setdefault(c, []).append((p, (p, c, False)))
        prev: dict[str, tuple[str, tuple[str, str, bool]] | None] = {target: None}
        queue = deque([target])
        while queue:
            f = queue.popleft()
            if f == source:
                break
            for nxt, edge in adj.get(f, []):
                if nxt not in prev:
                    prev[nxt] = (f, edge)
                    queue.append(nxt)
        if source not in prev:
            raise LogError(f"tf: no chain of transforms connects {target!r} to {source!r}", path=self.path)
        out = []
        f = source
        while prev[f] is not None:
            f_prev, edge = prev[f]  # type: ignore[misc]
            out.append(edge)
            f = f_prev
        return out[::-1]

    def _edge_at(self, parent: str, child: str, times: np.ndarray, tolerance_ns: int) -> np.ndarray:
        edge = self._edges[(parent, child)]
        t, trans, quats = edge.finalize()
        if edge.static or len(t) == 1:
            if not edge.static and len(t) == 1:
                off = np.abs(times - t[0])
                if (off > tolerance_ns).any():
                    bad = int(times[int(np.argmax(off))])
                    raise LogError(f"tf: {parent} -> {child} has one sample at t={t[0]} ns; no transform at t={bad} ns", path=self.path)
            return np.broadcast_to(make_T(quat_to_matrix(quats[-1]), trans[-1]), (len(times), 4, 4)).copy()
        lo_bad = times < t[0] - tolerance_ns
        hi_bad = times > t[-1] + tolerance_ns
        if lo_bad.any() or hi_bad.any():
            bad = int(times[int(np.argmax(lo_bad | hi_bad))])
            raise LogError(
                f"tf: {parent} -> {child} is known from t={t[0]} to {t[-1]} ns; no transform at t={bad} ns "
                f"(tolerance {tolerance_ns / 1e9:g} s)",
                path=self.path,
            )
        tc = np.clip(times, t[0], t[-1])
        j = np.clip(np.searchsorted(t, tc, side="right"), 1, len(t) - 1)
        t0, t1 = t[j - 1], t[j]
        u = np.where(t1 > t0, (tc - t0) / np.maximum(t1 - t0, 1), 0.0)
        p = trans[j - 1] + (trans[j] - trans[j - 1]) * u[:, None]
        q = slerp(quats[j - 1], quats[j], u)
        return make_T(quat_to_matrix(q), p)

    def covered(self, target: str, source: str, times, tolerance_ns: int = 0) -> np.ndarray:
        """Bool mask of the query times at which every dynamic edge of the chain has samples (± tolerance)."""
        times = np.asarray(times, dtype=np.int64)
        ok = np.ones(len(times), dtype=bool)
        for parent, child, _ in self.chain(target, source):
            edge = self._edges[(parent, child)]
            if edge.static:
                continue
            t = edge.finalize()[0]
            ok &= (times >= t[0] - tolerance_ns) & (times <= t[-1] + tolerance_ns)
        return ok

    def lookup(self, target: str, source: str, times, tolerance_ns: int = 0) -> np.ndarray:
        """(N, 4, 4) ``T_target_source`` at ``times`` (ns): maps ``source`` coordinates into ``target``."""
        times = np.atleast_1d(np.asarray(times, dtype=np.int64))
        T = np.broadcast_to(np.eye(4), (len(times), 4, 4)).copy()
        for parent, child, forward in self.chain(target, source):
            E = self._edge_at(parent, child, times, tolerance_ns)
            T = T @ (E if forward else np.linalg.inv(E))
        return T
