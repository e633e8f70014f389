"""Recording API the simulator run calls when ``--record`` is set: one episode log per episode.

Times are synthetic: step ``k`` is logged at ``k * step_period_s`` (the simulator has no clock).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.data.actions import Action
from evaltool.data.episode import Episode
from evaltool.data.observation import Observation
from evaltool.logs import schemas as S
from evaltool.logs.writer import EpisodeLogWriter, LogConfig


@dataclass(frozen=True)
class RecorderConfig:
    """Attributes:
    log: how the log file is written (compression, depth encoding, RGB format).
    step_period_s: logged time between two steps (s); also the replay rate in Foxglove.
    record_rgb: write RGB frames (JPEG/PNG); off keeps logs small.
    record_depth: write depth frames; off gives a trajectory-only log.
    """

    log: LogConfig = field(default_factory=LogConfig)
    step_period_s: float = 0.1
    record_rgb: bool = True
    record_depth: bool = True


class EpisodeRecorder:
    """Records one episode. Call ``on_step`` once for the start pose (action ``None``) and once per action."""

    def __init__(self, path: str | Path, episode: Episode, config: RecorderConfig | None = None):
        self.config = config or RecorderConfig()
        self.path = Path(path)
        self._writer = EpisodeLogWriter(self.path, self.config.log)
        self._writer.write_episode(episode, 0)
        self._step = -1

    def time_ns(self, step_index: int) -> int:
        return int(round(step_index * self.config.step_period_s * 1e9))

    @property
    def step_index(self) -> int:
        """Index of the last recorded step (-1 before the start pose)."""
        return self._step

    def on_step(self, position, heading: float | None, action: Action | int | str | None, distance_to_goal: float | None) -> None:
        self._step += 1
        name = None
        if action is not None:
            name = action if isinstance(action, str) else Action(int(action)).name
        self._writer.write_step(
            self.time_ns(self._step), self._step, position, heading, name,
            stop=name == "STOP", distance_to_goal=distance_to_goal,
        )  # fmt: skip

    def on_observation(self, obs: Observation, step_index: int) -> None:
        if not self.config.record_depth:
            return
        if not self.config.record_rgb and obs.rgb is not None:
            from dataclasses import replace

            obs = replace(obs, rgb=None)
        self._writer.write_observation(obs, self.time_ns(step_index))

    def on_decision(self, candidate_id: int | str | None, rationale: str = "", **fields: Any) -> None:
        """A decision at the current step (fields as :meth:`EpisodeLogWriter.write_decision`)."""
        k = max(self._step, 0)
        self._writer.write_decision(self.time_ns(k), k, candidate_id, rationale, **fields)

    def on_candidates(self, candidates: list[dict[str, Any]]) -> None:
        k = max(self._step, 0)
        self._writer.write_candidates(self.time_ns(k), k, candidates)

    def on_progress(self, active_index: int, completed, query=()) -> None:
        k = max(self._step, 0)
        self._writer.write_progress(self.time_ns(k), k, active_index, completed, query)

    def on_trigger(self, trigger: str, fired: bool, query=(), reason: str = "", **truth: Any) -> None:
        """One trigger evaluation; ``truth``: ``decision``, ``active``, ``judged``, ``visible``, ``relevant``
        (as :meth:`EpisodeLogWriter.write_trigger`)."""
        k = max(self._step, 0)
        self._writer.write_trigger(self.time_ns(k), k, trigger, fired, query, reason, **truth)

    def on_segmentation(self, segmenter: str, query, pixels: int, masks: int, seconds: float, entries=None) -> None:
        k = max(self._step, 0)
        self._writer.write_segmentation(self.time_ns(k), k, segmenter, query, pixels, masks, seconds, entries=entries)

    def on_record(self, channel, step_index: int, message: dict[str, Any]) -> None:
        """A JSON message on a small channel of ``schemas.CHANNELS`` (e.g. ``/truth/visibility``) at step
        ``step_index``'s time; its ``timestamp`` is filled in."""
        t = self.time_ns(step_index)
        self._writer._write_small(channel, t, {"timestamp": S.foxglove_time(t), "step_index": int(step_index), **message})

    def on_image(self, channel, step_index: int, payload: bytes) -> None:
        """An encoded image message on an image channel of ``schemas.CHANNELS`` at step ``step_index``'s time."""
        self._writer._write_image(channel, self.time_ns(step_index), payload)

    def on_bev(self, image_rgb) -> None:
        self._writer.write_bev(self.time_ns(max(self._step, 0)), image_rgb)

    def on_landmarks(self, entries: list[dict[str, Any]]) -> None:
        self._writer.write_landmarks(self.time_ns(max(self._step, 0)), entries)

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
