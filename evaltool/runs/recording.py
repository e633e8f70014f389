"""``--record``: the episode log of a run, written while the episode runs.

:class:`RecordingEnv` wraps a :class:`~evaltool.sim.env.SimEnv`: each action is logged as a step
with the simulator's geodesic distance to goal, and the observation of every k-th step (rendered
here when the policy did not render it, e.g. the reference policy's ``goto``), with its privileged
visibility truth (:mod:`evaltool.logs.truth`). :class:`RecordingHooks`
logs a policy's decisions: candidates, the choice with its rationale, the BEV of every k-th decision.
"""

from __future__ import annotations

from pathlib import Path

from evaltool.agent.policy import EpisodeHooks
from evaltool.agent.truth import GroundTruth
from evaltool.io.jsonfiles import loads
from evaltool.logs.recorder import EpisodeRecorder, RecorderConfig
from evaltool.logs.truth import TruthRecorder
from evaltool.logs.writer import LogConfig
from evaltool.metrics.perception import from_block, summarize
from evaltool.runs.config import RecordConfig
from evaltool.sim.driver import drive_to


def make_recorder(path: Path, episode, cfg: RecordConfig, metadata: dict[str, str] | None = None):
    """An ``EpisodeRecorder`` for ``episode`` at ``path``; ``metadata`` goes into the log's metadata record."""
    log = LogConfig(compression=cfg.compression, depth_encoding=cfg.depth_encoding, metadata=dict(metadata or {}))
    return EpisodeRecorder(path, episode, RecorderConfig(log=log, record_rgb=cfg.rgb, record_depth=cfg.observation_every > 0))


class RecordingEnv:
    """A SimEnv whose actions and observations also go to an ``EpisodeRecorder``."""

    def __init__(self, env, recorder, cfg: RecordConfig):
        self._env = env
        self._recorder = recorder
        self._every = cfg.observation_every
        self._last_obs_step = -1
        self._truth = None
        if cfg.truth:
            handle = GroundTruth.from_env(env)  # privileged: the recorder writes the truth a replay scores with
            self._truth = None if handle is None else TruthRecorder(recorder, env.episode, handle, instances=cfg.truth_instances)

    def __getattr__(self, name):
        return getattr(self._env, name)

    def _log_step(self, action) -> None:
        env = self._env
        self._recorder.on_step(env.position, env.heading, action, float(env.distance_to_goal(env.position)[0]))

    def _log_observation(self, obs=None):
        k = self._env.num_actions
        if self._every and k % self._every == 0 and k != self._last_obs_step:
            obs = obs if obs is not None else self._env.observe()
            frame = self._env.rendered_truth() if self._truth is not None else None  # obs with its instance image
            if frame is not None:  # before the frame: the reader pairs an instance image with the next depth
                self._truth.on_frame(frame, k, self._env.position)
            self._recorder.on_observation(obs, k)
            self._last_obs_step = k
        return obs

    def reset(self):
        obs = self._env.reset()
        self._last_obs_step = -1
        self._log_step(None)
        self._log_observation(obs)
        return obs

    def act(self, action) -> bool:
        collided = self._env.act(action)
        self._log_step(action)
        if not self._env.done:
            self._log_observation()
        return collided

    def step(self, action):
        self._env.act(action)
        self._log_step(action)
        obs = self._env.observe()
        self._log_observation(obs)
        return obs

    def observe(self):
        return self._log_observation(self._env.observe())

    def goto(self, waypoint_habitat, tolerance: float | None = None, max_actions: int | None = None):
        return drive_to(self, waypoint_habitat, tolerance=tolerance, max_actions=max_actions)


class RecordingHooks(EpisodeHooks):
    """Decisions into the episode log; the BEV of every ``bev_every``-th decision."""

    def __init__(self, recorder, cfg: RecordConfig, env: RecordingEnv | None = None):
        self._recorder = recorder
        self._bev_every = cfg.bev_every
        self._truth = None if env is None else env._truth  # privileged: the truth the log is scored with

    def on_decision(self, index, *, candidates, candidate_id, rationale, target=None, stop=False,
                    decision_maker="", bev=None, subinstruction_complete=False, cache_key=None) -> None:
        rec = self._recorder
        if candidates:
            rec.on_candidates(candidates)
        rec.on_decision(candidate_id, rationale, target=target, stop=stop, decision_maker=decision_maker,
                        subinstruction_complete=subinstruction_complete, cache_key=cache_key)
        if bev is not None and self._bev_every and index % self._bev_every == 0:
            rec.on_bev(bev())

    def on_progress(self, index, active, completed, query) -> None:
        self._recorder.on_progress(active, completed, query)

    def on_perception(self, index, record, *, trigger, segmenter, landmarks=None) -> None:
        rec = self._recorder
        rec.on_trigger(trigger, record["fired"], record["query"], record["reason"], decision=index,
                       active=record["active"], judged=record["judged"], visible=record["visible"],
                       relevant=record["relevant"], relevant_unlocalized=record.get("relevant_unlocalized"),
                       lookahead=record.get("lookahead", ()), prompted=record.get("prompted"))
        if self._truth is not None and record.get("relevant"):
            self._truth.on_objects(record["relevant"], record["step"])
        if record["fired"]:
            changed = [e for e in landmarks or () if e["id"] in set(record["updated"])]
            rec.on_segmentation(segmenter, record["query"], record["pixels"], record["segments"], record["seconds"],
                                entries=changed)
        if landmarks is not None:
            rec.on_landmarks(landmarks)


def with_perception(summary_json: str, rows_path: Path, n_boot: int = 1000) -> str:
    """The run summary with the pooled perception metrics of every row of ``rows_path`` that has a
    ``stats.perception`` block (rows of earlier, resumed sessions included); unchanged without any."""
    import json

    eps = []
    if Path(rows_path).is_file():
        for line in Path(rows_path).read_text().splitlines():
            row = loads(line) if line.strip() else {}
            block = (row.get("stats") or {}).get("perception")
            if block is not None:
                eps.append(from_block(row["episode_id"], block))
    if not eps:
        return summary_json
    d = json.loads(summary_json)
    d["perception"] = summarize(eps, n_boot=n_boot, seed=0)
    return json.dumps(d, indent=2)
