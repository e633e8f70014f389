"""``GroundTruth``: the one handle through which privileged components read what the simulator knows.

The runner builds it from the :class:`~evaltool.sim.env.SimEnv` of an episode (scene objects, the
episode's goals and gold sub-instructions, the navigable map's geodesic distance field) and the
SparseNav loop hands it only to components whose class declares ``privileged = True`` (the oracle
decision maker, the annotated instruction manager, the oracle segmenter, the visibility stand-in).
Every other component gets ``None`` in its place and a goal-free :class:`~evaltool.agent.task.TaskView`;
each privileged component names itself as a stand-in in the run manifest.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from evaltool.data.episode import SubInstruction
from evaltool.errors import PerceptionError


class GroundTruth:
    """What a privileged component may ask of the simulator.

    Args:
        objects: object id -> ``SceneObject`` (category, centre) of the episode's scene.
        sub_instructions: the benchmark's gold decomposition (text, labels, landmark object ids).
        goal_distance: (N, 3) Habitat points -> (N,) geodesic distance to the nearest goal (m).
        episode_id: for error messages.
    """

    privileged = True

    def __init__(self, objects: dict, sub_instructions: tuple[SubInstruction, ...],
                 goal_distance: Callable[[np.ndarray], np.ndarray] | None, episode_id: str = ""):
        self._objects = dict(objects)
        self._subs = tuple(sub_instructions)
        self._goal_distance = goal_distance
        self.episode_id = str(episode_id)
        ids = np.array(sorted(self._objects), dtype=np.int64)
        self._ids = ids
        self._centres = (np.stack([np.asarray(self._objects[i].center, dtype=float) for i in ids])
                         if len(ids) else np.zeros((0, 3)))
        by_category: dict[str, list[int]] = {}
        for i in ids.tolist():
            by_category.setdefault(self._objects[i].category, []).append(i)
        self._by_category = {c: np.array(v, dtype=np.int64) for c, v in by_category.items()}
        for v in self._by_category.values():
            v.setflags(write=False)  # handed out as they are

    @classmethod
    def from_env(cls, env) -> GroundTruth | None:
        """The handle of a simulator episode; ``None`` for an env without truth (e.g. a log replay)."""
        scene, episode = getattr(env, "scene", None), getattr(env, "episode", None)
        distance = getattr(env, "distance_to_goal", None)
        if scene is None or episode is None or distance is None:
            return None

        def goal_distance(points) -> np.ndarray:
            return np.asarray(distance(np.asarray(points, dtype=float).reshape(-1, 3)), dtype=float)

        return cls(scene.objects, tuple(episode.sub_instructions), goal_distance, str(episode.episode_id))

    # --- goal -------------------------------------------------------------------------------------
    def goal_distance(self, points) -> np.ndarray:
        """(N, 3) Habitat points -> (N,) geodesic distance to the nearest goal (m)."""
        if self._goal_distance is None:
            raise PerceptionError("this episode's ground truth has no goal distance", record=self.episode_id)
        return self._goal_distance(points)

    # --- objects ----------------------------------------------------------------------------------
    @property
    def object_ids(self) -> np.ndarray:
        """(M,) int64 object ids of the scene, ascending."""
        return self._ids

    @property
    def categories(self) -> tuple[str, ...]:
        """The scene's object categories, sorted."""
        return tuple(sorted({o.category for o in self._objects.values()}))

    def has(self, object_id: int) -> bool:
        return int(object_id) in self._objects

    def category(self, object_id: int) -> str:
        """The category of an object id; an id the scene lacks is an error."""
        obj = self._objects.get(int(object_id))
        if obj is None:
            raise PerceptionError(f"object id {object_id} is not in the scene", record=self.episode_id)
        return obj.category

    def centre(self, object_id: int) -> np.ndarray:
        """(3,) box centre of an object (m, Habitat frame)."""
        obj = self._objects.get(int(object_id))
        if obj is None:
            raise PerceptionError(f"object id {object_id} is not in the scene", record=self.episode_id)
        return np.asarray(obj.center, dtype=float)

    def centres(self, object_ids) -> np.ndarray:
        """(N, 3) centres of several ids (each must exist)."""
        ids = np.asarray(object_ids, dtype=np.int64).reshape(-1)
        idx = np.searchsorted(self._ids, ids)
        ok = (idx < len(self._ids)) & (self._ids[np.minimum(idx, len(self._ids) - 1)] == ids) if len(self._ids) else ids < -1
        if not np.all(ok):
            raise PerceptionError(f"object ids {ids[~ok].tolist()} are not in the scene", record=self.episode_id)
        return self._centres[idx]

    def objects_of(self, category: str) -> np.ndarray:
        """Object ids of one category, ascending (empty when the scene has none)."""
        return self._by_category.get(category, np.zeros(0, dtype=np.int64))

    def objects_in(self, categories) -> np.ndarray:
        """Object ids of any of several categories (each category's ascending, in the given order)."""
        parts = [self.objects_of(c) for c in categories]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

    def visible_objects(self, instance_ids) -> dict[int, int]:
        """Object id -> pixel count in an instance image (-1 and ids the scene lacks are ignored)."""
        if instance_ids is None:
            raise PerceptionError("this observation has no instance image: visibility is unknown", record=self.episode_id)
        ids, counts = np.unique(np.asarray(instance_ids).ravel(), return_counts=True)
        keep = ids >= 0
        return {int(i): int(c) for i, c in zip(ids[keep], counts[keep], strict=True) if int(i) in self._objects}

    # --- instruction ------------------------------------------------------------------------------
    @property
    def sub_instructions(self) -> tuple[SubInstruction, ...]:
        """The benchmark's gold decomposition (empty when it has none)."""
        return self._subs

    def landmark_ids(self, index: int) -> tuple[int, ...]:
        """Object ids of gold sub-instruction ``index``'s landmarks (ids that are not integers are skipped)."""
        if not 0 <= index < len(self._subs):
            return ()
        return tuple(int(x) for x in self._subs[index].landmark_ids if str(x).lstrip("-").isdigit())
