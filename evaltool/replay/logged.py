"""What an episode log gives the open-loop replay's driver: the logged agent, its frames in order, the
logged candidate sets, the truth track and, for a privileged decision maker, the scene's ground truth."""

from __future__ import annotations

import numpy as np

from evaltool.agent.truth import GroundTruth
from evaltool.data.pose import habitat_to_plane
from evaltool.errors import ConfigError
from evaltool.logs import schemas as S
from evaltool.logs.truth import load_sidecar
from evaltool.replay.env import CostMeter
from evaltool.replay.sources import ReplaySource
from evaltool.scenes.resolve import open_scene
from evaltool.sim.geodesic import distances_to_goal
from evaltool.sim.navigable import compute_navigable_map


def plane(position) -> np.ndarray:
    """A logged (3,) habitat position on the map plane."""
    return habitat_to_plane(np.asarray(position, dtype=float).reshape(3))


def scene_truth(episode, preset, scenes_root: str, cache: dict | None = None) -> GroundTruth:
    """Privileged: the :class:`~evaltool.agent.truth.GroundTruth` handle of a logged episode, from its
    scene (objects, categories, centres) and the geodesic distance to its goal on the scene's navigable
    map; what a privileged component (the oracle) needs. The replay itself never steps a simulator."""
    start = np.asarray(episode.start_position, dtype=float)
    key = (episode.scene_id, str(scenes_root), preset.name)
    cache = {} if cache is None else cache
    item = cache.get(key)
    if item is None or not bool(item[1].is_navigable(start)):
        scene = item[0] if item is not None else open_scene(episode.scene_id, scenes_root)
        item = (scene, compute_navigable_map(scene, preset.agent_radius, preset.agent_height, start=start))
        cache[key] = item
    scene, navmap = item
    goals = episode.goal_positions if episode.goals else None

    def goal_distance(points) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.min(np.stack([distances_to_goal(navmap, pts, g) for g in goals]), axis=0)

    return GroundTruth(scene.objects, tuple(episode.sub_instructions), goal_distance if goals is not None else None,
                       str(episode.episode_id))


def truth_track(reader, src: ReplaySource, frame_steps: dict[int, int]):
    """The log's visibility truth (``/truth/visibility``), else its sidecar's, else ``None``."""
    track = reader.visibility_truth()
    if track is None and src.sidecar is not None:
        track = load_sidecar(src.sidecar, steps=frame_steps)
    return track


def logged_candidates(reader) -> dict[int, list[list[dict]]]:
    """The logged candidate sets by step (in log order)."""
    out: dict[int, list[list[dict]]] = {}
    for _, m in reader.messages(S.CANDIDATES.topic):
        out.setdefault(int(m["step_index"]), []).append(m["candidates"])
    return out


class LoggedAgent:
    """The env-like view of the logged agent that the episode loop reads (pose, step count, preset,
    episode): open loop, it only moves to the logged pose of the step it is set to."""

    done = False

    def __init__(self, episode, preset, steps: dict[int, dict]):
        self.episode, self.preset, self._steps = episode, preset, steps
        self.num_actions = min(steps) if steps else 0

    def at(self, step: int) -> LoggedAgent:
        self.num_actions = int(step)
        return self

    @property
    def plane_position(self) -> np.ndarray:
        return plane(self._steps[self.num_actions]["position"])

    @property
    def heading(self) -> float:
        h = self._steps[self.num_actions].get("heading")
        return 0.0 if h is None else float(h)

    def step(self, action):  # pragma: no cover - the loop's execution is never run in a replay
        raise ConfigError("open-loop replay: the logged agent does not act")


class LogFrameStream:
    """The log's frames in order; :meth:`upto` gives every frame at or before a step to ``observe``
    (the loop's step 1, M_G).

    Frames logged after ``cutoff_ns`` (a damaged log's last pose) are not used: their pose would be a
    stale one; they are counted in ``dropped``.
    """

    def __init__(self, it, observe, meter: CostMeter, cutoff_ns: int | None = None):
        self._it, self._observe, self._meter = it, observe, meter
        self._cutoff = cutoff_ns
        self.count = self.dropped = 0
        self.last = None
        self._next = self._pull()

    def _pull(self):
        for obs in self._it:
            if self._cutoff is not None and obs.timestamp_ns > self._cutoff:
                self.dropped += 1
                continue
            return obs
        return None

    def upto(self, step: int) -> None:
        while self._next is not None and self._next.extras.get("step_index", -1) <= step:
            obs = self._next
            with self._meter.measure("geometry.map_update", pixels=int(obs.depth.size)):
                self._observe(obs)
            self.last = obs
            self.count += 1
            self._next = self._pull()

    def rest(self) -> None:
        self.upto(1 << 62)


def frame_cutoff(reader, frame_steps: dict[int, int]) -> int | None:
    """A damaged log's last usable frame time (ns): frames past the last surviving pose would get a
    stale one; ``None`` for an undamaged log."""
    if not reader.damage:
        return None
    cam_t = [t for t, m in reader.messages(S.TF.topic) if m.get("child_frame_id") == S.CAMERA_FRAME]
    return min(max(cam_t, default=-1), max(frame_steps, default=-1))
