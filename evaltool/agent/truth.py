"""``GroundTruth``: the one handle through which privileged components read what the simulator knows.

The runner builds it from the :class:`~evaltool.sim.env.SimEnv` of an episode (scene objects, the
episode's goals and gold sub-instructions, the navigable map's geodesic distance field and shortest
paths, the instance image of the current frame) and the SparseNav loop hands it only to components
whose class declares ``privileged = True`` (the oracle decision maker, the annotated instruction
manager, the oracle segmenter, the visibility stand-in); the ``reference`` policy reads its path
through it too. Every other component gets ``None`` in its place, a goal-free
:class:`~evaltool.agent.task.TaskView` and frames without an instance image
(:class:`~evaltool.data.observation.Observation`); each privileged component names itself as a
stand-in in the run manifest.

The instance image is served per frame: :meth:`GroundTruth.frame` gives the current frame (the one
the loop perceives at this decision) as a :class:`~evaltool.data.observation.TruthFrame`, and
:meth:`GroundTruth.instance_image` its instance image. A simulator's handle renders it for the current
pose (``SimEnv.truth_frame``); an open-loop replay feeds the logged frames to a :class:`LoggedFrames`
source as it goes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from evaltool.data.episode import SubInstruction
from evaltool.data.observation import Observation, TruthFrame
from evaltool.errors import PerceptionError

#: ``frames(object_ids=None, pad=0)``: the current frame with its instance image (``SimEnv.truth_frame``)
FrameSource = Callable[..., TruthFrame]


class LoggedFrames:
    """The frame source of an open-loop replay: :meth:`feed` takes each logged frame as the loop
    observes it and returns its public part; the handle then serves the last one (whole: a log has
    no partial frames). Before the first frame there is none."""

    def __init__(self):
        self.current: TruthFrame | None = None

    def feed(self, frame: Observation) -> Observation:
        """Keep ``frame`` (a :class:`TruthFrame`, or an observation without instance image) as the
        current one; what the loop may see of it."""
        self.current = frame if isinstance(frame, TruthFrame) else TruthFrame.of(frame, None)
        return self.current.public()

    def __call__(self, object_ids=None, pad: int = 0) -> TruthFrame:
        if self.current is None:
            raise PerceptionError("no logged frame has been replayed yet: there is no current frame")
        return self.current


class GroundTruth:
    """What a privileged component may ask of the simulator.

    Args:
        objects: object id -> ``SceneObject`` (category, centre) of the episode's scene.
        sub_instructions: the benchmark's gold decomposition (text, labels, landmark object ids).
        goal_distance: (N, 3) Habitat points -> (N,) geodesic distance to the nearest goal (m).
        episode_id: for error messages.
        frames: the source of the current frame with its instance image (:data:`FrameSource`), or
            ``None`` (:meth:`set_frames` may give it later).
        goal_path: (3,) Habitat start -> (N, 3) shortest geodesic path to the nearest goal, or ``None``.
        navigable: (N, 2) plane points -> (N,) bool on the navigable map, or ``None``.
        instances_at: (frame, stride) -> the instance image at that frame's camera pose, every
            ``stride``-th pixel (the simulator's renderer), or ``None`` (a log replay: only the
            current frame's, through ``frames``).
    """

    privileged = True

    def __init__(self, objects: dict, sub_instructions: tuple[SubInstruction, ...],
                 goal_distance: Callable[[np.ndarray], np.ndarray] | None, episode_id: str = "", *,
                 frames: FrameSource | None = None, goal_path: Callable[[np.ndarray], np.ndarray] | None = None,
                 navigable: Callable[[np.ndarray], np.ndarray] | None = None,
                 instances_at: Callable[[object, int], np.ndarray] | None = None):
        self._objects = dict(objects)
        self._subs = tuple(sub_instructions)
        self._goal_distance = goal_distance
        self._frames = frames
        self._goal_path = goal_path
        self._navigable = navigable
        self._instances_at = instances_at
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

        navmap = getattr(env, "navmap", None)
        renderer = getattr(env, "renderer", None)
        instances_at = None
        if renderer is not None and hasattr(renderer, "render"):
            def instances_at(frame, stride: int) -> np.ndarray:
                _, ids, _ = renderer.render(frame.intrinsics, frame.T_world_camera, with_rgb=False, stride=stride)
                return ids

        return cls(scene.objects, tuple(episode.sub_instructions), goal_distance, str(episode.episode_id),
                   frames=getattr(env, "truth_frame", None), goal_path=getattr(env, "path_to_goal", None),
                   navigable=None if navmap is None else navmap.is_navigable_plane, instances_at=instances_at)

    # --- goal -------------------------------------------------------------------------------------
    def goal_distance(self, points) -> np.ndarray:
        """(N, 3) Habitat points -> (N,) geodesic distance to the nearest goal (m)."""
        if self._goal_distance is None:
            raise PerceptionError("this episode's ground truth has no goal distance", record=self.episode_id)
        return self._goal_distance(points)

    def goal_path(self, start) -> np.ndarray:
        """(N, 3) Habitat points of the shortest geodesic path from ``start`` to the nearest goal."""
        if self._goal_path is None:
            raise PerceptionError("this episode's ground truth has no geodesic paths", record=self.episode_id)
        return self._goal_path(np.asarray(start, dtype=float))

    def is_navigable_plane(self, points) -> np.ndarray:
        """(N, 2) plane points -> (N,) bool: on the simulator's navigable map."""
        if self._navigable is None:
            raise PerceptionError("this episode's ground truth has no navigable map", record=self.episode_id)
        return self._navigable(points)

    # --- frames -----------------------------------------------------------------------------------
    def set_frames(self, frames: FrameSource) -> None:
        """The source of the current frame (an open-loop replay's :class:`LoggedFrames`)."""
        self._frames = frames

    def frame(self, object_ids=None, pad: int = 0) -> TruthFrame:
        """The current frame with its instance image (``instance_ids`` ``None`` where the source has
        none). With ``object_ids``, a frame that may be cast only where those objects can show and
        ``pad`` pixels around (``SimEnv.observation_of``), for a reader of those pixels only."""
        if self._frames is None:
            raise PerceptionError("this episode's ground truth has no frames", record=self.episode_id)
        return self._frames(object_ids, pad)

    def instance_image(self, step: int | None = None) -> np.ndarray:
        """(H, W) int32 object id per pixel (-1 none) of the current frame; with ``step``, an error
        unless the current frame is that step's (``extras`` ``step``, or ``step_index`` of a log)."""
        f = self.frame()
        if step is not None:
            at = f.extras.get("step", f.extras.get("step_index"))
            if at != step:
                raise PerceptionError(f"the current frame is of step {at}, not {step}: only the current frame's "
                                      "instance image is known", record=self.episode_id)
        if f.instance_ids is None:
            raise PerceptionError("this frame has no instance image", record=self.episode_id)
        return f.instance_ids

    @property
    def renders_instances(self) -> bool:
        """Whether :meth:`instances_at` can give the instance image at any frame's pose."""
        return self._instances_at is not None

    def instances_at(self, frame, stride: int = 1) -> np.ndarray:
        """(H/stride, W/stride) int32 object id per pixel (-1 none) at ``frame``'s camera pose (its
        intrinsics and ``T_world_camera``), every ``stride``-th pixel along both axes: what the
        simulator's camera saw there (a frame of E_t, after the loop moved on)."""
        if self._instances_at is None:
            raise PerceptionError("this episode's ground truth renders no instance images (only the current "
                                  "frame's is known)", record=self.episode_id)
        return self._instances_at(frame, int(stride))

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
