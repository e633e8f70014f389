"""``ReplayEnv``: step through a log's observations so geometry and perception components run on them.

The replay is open loop: actions do not change what comes next. ``CostMeter`` counts what a perception
component actually ran (calls, pixels passed in, wall seconds), per component name.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.data.observation import Observation
from evaltool.errors import SimulationError
from evaltool.logs.reader import EpisodeLogReader


@dataclass
class CallCost:
    calls: int = 0
    pixels: int = 0
    seconds: float = 0.0


@dataclass
class CostMeter:
    """Per-component counts of the calls that ran on replayed frames."""

    costs: dict[str, CallCost] = field(default_factory=dict)

    def call(self, name: str, fn: Callable[..., Any], obs: Observation, *args: Any, **kwargs: Any) -> Any:
        """Run ``fn(obs, *args, **kwargs)`` and count it: one call, the pixels of the image it gets."""
        image = obs.rgb if obs.rgb is not None else obs.depth
        t0 = time.perf_counter()
        try:
            return fn(obs, *args, **kwargs)
        finally:
            c = self.costs.setdefault(name, CallCost())
            c.calls += 1
            c.pixels += int(image.shape[0] * image.shape[1])
            c.seconds += time.perf_counter() - t0

    @contextmanager
    def measure(self, name: str, pixels: int = 0):
        """Count the ``with`` block as one call of ``name`` with ``pixels`` input pixels and its wall time."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            c = self.costs.setdefault(name, CallCost())
            c.calls += 1
            c.pixels += int(pixels)
            c.seconds += time.perf_counter() - t0

    def summary(self) -> dict[str, dict[str, float]]:
        return {k: {"calls": v.calls, "pixels": v.pixels, "seconds": v.seconds} for k, v in self.costs.items()}


class ReplayEnv:
    """reset() -> first Observation; step(action) -> next Observation; ``done`` after the last frame."""

    def __init__(self, log_path: str | Path, recover: bool = False, decode_rgb: bool = True):
        self.path = Path(log_path)
        self.reader = EpisodeLogReader(self.path, recover=recover)
        self.episode = self.reader.episode()
        self.meter = CostMeter()
        self._decode_rgb = decode_rgb
        self._it: Iterator[Observation] | None = None
        self._next: Observation | None = None
        self.frame_index = -1
        self.actions: list[Any] = []

    @property
    def done(self) -> bool:
        return self._it is not None and self._next is None

    def _advance(self) -> Observation:
        current = self._next
        assert self._it is not None and current is not None
        self._next = next(self._it, None)
        self.frame_index += 1
        return current

    def reset(self) -> Observation:
        self._it = self.reader.observations(decode_rgb=self._decode_rgb)
        self._next = next(self._it, None)
        self.frame_index = -1
        self.actions = []
        if self._next is None:
            raise SimulationError("the log has no observation to replay", path=self.path)
        return self._advance()

    def step(self, action: Any = None) -> Observation:
        """The next logged frame; ``action`` is recorded (open loop: it does not steer the replay)."""
        if self._it is None:
            raise SimulationError("step() before reset()", path=self.path)
        if self.done:
            raise SimulationError(f"step() after the last of {self.frame_index + 1} frames", path=self.path)
        self.actions.append(action)
        return self._advance()

    def logged_decisions(self) -> list[dict]:
        """The decisions the original run logged (for a log replay policy)."""
        return self.reader.decisions()

    def close(self) -> None:
        self.reader.close()

    def __enter__(self) -> ReplayEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
