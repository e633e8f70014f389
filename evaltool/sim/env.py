"""The closed-loop simulator: an agent with VLN-CE's discrete actions in a ray-cast scene.

Pose: Habitat position (the base, at floor level) and heading (0 faces -Z, positive turns left);
in the plane (X2 = -z, Y2 = -x) heading theta faces (cos theta, sin theta). FORWARD moves
``forward_step`` along the heading with collisions against the navigable map (sliding per the
preset, see :mod:`evaltool.sim.motion`); LEFT / RIGHT turn by ``turn_angle``; LOOK_UP / LOOK_DOWN
tilt the camera where the preset has a tilt angle; STOP ends the episode. After ``max_steps``
actions the episode ends without STOP. Every action is recorded; :meth:`SimEnv.trajectory` gives
the Trajectory the metrics score, with the simulator's geodesic distance to the goal per record.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.episode import Episode
from evaltool.data.observation import Observation, TruthFrame
from evaltool.data.pose import camera_pose_habitat, quaternion_to_heading, wrap_angle
from evaltool.data.trajectory import Trajectory
from evaltool.errors import SimulationError
from evaltool.scenes.scene import NO_OBJECT, Scene
from evaltool.sim.driver import drive_to
from evaltool.sim.geodesic import distances_to_goal, shortest_path
from evaltool.sim.motion import try_move
from evaltool.sim.navigable import NavigableMap, compute_navigable_map
from evaltool.sim.presets import SimPreset, get_preset
from evaltool.sim.render import DepthNoise, Renderer
from evaltool.sim.sparse import SparseFrames

#: :meth:`SimEnv.observation_of` renders the whole frame when its window holds more of the image than this
WHOLE_SHARE = 0.6


class SimEnv:
    """One episode in one scene.

    Args:
        scene: the scene (Habitat frame).
        episode: start pose and goals (its ``scene_id`` is not checked against ``scene``).
        preset: a :class:`SimPreset` or its name (``"r2r"``, ``"rxr"``).
        navmap: a navigable map of the scene to reuse (it must contain the start); built from the
            preset's agent radius and height when omitted.
        renderer: a :class:`Renderer` of the scene to reuse.
        noise: depth noise, seeded from ``noise.seed`` at every :meth:`reset`; ``None``: clean depth.
        max_steps: overrides the preset's step limit.
        render_rgb: render the RGB image in :meth:`observe` (``False`` leaves ``Observation.rgb``
            ``None`` and saves the shading and, where the cameras differ, a second cast).
        frames: sparse frames (:class:`~evaltool.sim.sparse.SparseFrames`: a pixel stride, a ceiling):
            :meth:`observe` casts only the pixels a reader that takes no more between decisions reads
            (depth 0, i.e. invalid, elsewhere; no instance ids, no RGB; it needs ``render_rgb=False``);
            :meth:`full_observation` renders the same pose's whole frame when needed. Every rendered
            pixel equals the full frame's, depth noise included, so a reader of only those pixels acts
            exactly as with full frames. ``None``: whole frames.
    """

    def __init__(
        self,
        scene: Scene,
        episode: Episode,
        preset: str | SimPreset = "r2r",
        *,
        navmap: NavigableMap | None = None,
        renderer: Renderer | None = None,
        noise: DepthNoise | None = None,
        max_steps: int | None = None,
        render_rgb: bool = True,
        frames: SparseFrames | None = None,
    ):
        self.scene = scene
        self.render_rgb = bool(render_rgb)
        self.frames = frames if frames is not None else SparseFrames()
        if self.frames.sparse and self.render_rgb:
            raise SimulationError("sparse frames (frame_stride > 1, frame_ceiling) render depth only: they need "
                                  "render_rgb=False", record=episode.episode_id)
        self.episode = episode
        self.preset = get_preset(preset)
        self.max_steps = self.preset.max_steps if max_steps is None else int(max_steps)
        self.noise = noise
        self._renderer = renderer
        self.navmap = navmap if navmap is not None else self._build_navmap()
        start = np.asarray(episode.start_position, dtype=float)
        if not bool(self.navmap.is_navigable(start)):
            raise SimulationError(
                f"start {np.round(start, 3).tolist()} is outside navigable space of scene {scene.scene_id}",
                path=scene.source or scene.scene_id,
                record=episode.episode_id,
            )
        self._rng = None
        self._started = False
        self._resets = 0
        # (pose key, truth frame, noise generator before its draws, its public observation)
        self._last: tuple | None = None
        self._window: tuple | None = None  # (pose key, cast (flat bool), raw depth, ids) of observation_of

    def _build_navmap(self) -> NavigableMap:
        try:
            return compute_navigable_map(
                self.scene,
                agent_radius=self.preset.agent_radius,
                agent_height=self.preset.agent_height,
                start=np.asarray(self.episode.start_position, dtype=float),
            )
        except SimulationError as exc:
            raise SimulationError(f"scene {self.scene.scene_id}: {exc.message}", path=exc.path,
                                  record=self.episode.episode_id) from exc

    @property
    def renderer(self) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer(self.scene)
        return self._renderer

    # --- state ----------------------------------------------------------------------------------
    def reset(self) -> Observation:
        """Put the agent at the episode's start; returns the first observation."""
        self._height = float(self.episode.start_position[1])
        start = np.asarray(self.episode.start_position, dtype=float)
        self._plane = np.array([-start[2], -start[0]])
        self._heading = float(wrap_angle(quaternion_to_heading(self.episode.start_rotation)))
        self._pitch = 0.0
        self._positions = [self.position]
        self._headings = [self._heading]
        self._actions = [-1]
        self._collisions = [False]
        self._stopped = False
        self._collided = False
        self._rng = self.noise.generator() if self.noise is not None else None
        self._started = True
        self._resets += 1
        self._last = None
        return self.observe()

    @property
    def position(self) -> np.ndarray:
        """(3,) Habitat position of the agent's base."""
        return np.array([-self._plane[1], self._height, -self._plane[0]])

    @property
    def heading(self) -> float:
        return self._heading

    @property
    def plane_position(self) -> np.ndarray:
        return self._plane.copy()

    @property
    def num_actions(self) -> int:
        return len(self._actions) - 1

    @property
    def done(self) -> bool:
        """STOP was called or the step limit reached."""
        return self._started and (self._stopped or self.num_actions >= self.max_steps)

    # --- acting ---------------------------------------------------------------------------------
    def step(self, action: Action) -> Observation:
        """Apply one action and return the observation after it."""
        self.act(action)
        return self.observe()

    def act(self, action: Action) -> bool:
        """Apply one action without rendering; returns whether it collided."""
        if not self._started:
            raise SimulationError("step() before reset()", record=self.episode.episode_id)
        if self.done:
            raise SimulationError(
                f"the episode is over ({'STOP called' if self._stopped else f'{self.max_steps}-step limit'})",
                record=self.episode.episode_id,
            )
        action = Action(action)
        collided = False
        if action == Action.STOP:
            self._stopped = True
        elif action == Action.FORWARD:
            step = self.preset.forward_step * np.array([math.cos(self._heading), math.sin(self._heading)])
            self._plane, collided = try_move(self.navmap, self._plane, self._plane + step, self.preset.allow_sliding)
        elif action in (Action.LEFT, Action.RIGHT):
            sign = 1.0 if action == Action.LEFT else -1.0
            self._heading = float(wrap_angle(self._heading + sign * self.preset.turn_angle))
        else:
            if self.preset.tilt_angle <= 0:
                raise SimulationError(f"preset {self.preset.name!r} has no {action.name} action",
                                      record=self.episode.episode_id)
            sign = 1.0 if action == Action.LOOK_UP else -1.0
            self._pitch = float(np.clip(self._pitch + sign * self.preset.tilt_angle, -math.pi / 2, math.pi / 2))
        self._collided = collided
        self._positions.append(self.position)
        self._headings.append(self._heading)
        self._actions.append(int(action))
        self._collisions.append(collided)
        return collided

    def goto(self, waypoint_habitat, tolerance: float | None = None, max_actions: int | None = None):
        """Drive to a waypoint with discrete actions along the geodesic path (see
        :func:`evaltool.sim.driver.drive_to`); every action is recorded."""
        return drive_to(self, waypoint_habitat, tolerance=tolerance, max_actions=max_actions)

    # --- sensing --------------------------------------------------------------------------------
    def camera_pose(self) -> np.ndarray:
        eye = self.position + np.array([0.0, self.preset.camera_height, 0.0])
        return camera_pose_habitat(eye, self._heading, self._pitch)

    def observe(self) -> Observation:
        """Render the current view: depth at the depth camera, RGB at the RGB camera (with sparse
        ``frames``: a sparse frame, see the class doc); the instance image stays here
        (:meth:`truth_frame`)."""
        if self.frames.sparse:
            self._observe_sparse()
        else:
            self._observe_full(self._rng)
        return self._last[3]

    def full_observation(self) -> Observation:
        """The whole frame of the current pose: the last :meth:`observe`'s observation when it was
        full, else that pose rendered in full with the same depth noise draws (nothing advances).
        Pixels :meth:`observation_of` cast for this pose are not cast again."""
        self._whole()
        return self._last[3]

    def _whole(self) -> None:
        """Make ``_last`` the whole frame of the current pose (:meth:`full_observation`)."""
        if self._last is not None and self._last[0] == self._pose_key():
            frame, rng = self._last[1], self._last[2]
            if not frame.extras.get("sparse"):
                return
            if self._window is not None and self._window[0] == self._pose_key():
                self._whole_from_window(rng)
                return
            self._observe_full(None if rng is None else copy.deepcopy(rng))
            return
        self._observe_full(self._rng)  # acted since the last observe: what observe() gives

    # --- privileged frames (the GroundTruth handle's source) --------------------------------------
    def truth_frame(self, object_ids=None, pad: int = 0) -> TruthFrame:
        """Privileged: the current pose's frame with its instance image: the whole frame
        (:meth:`full_observation`'s pixels), or with ``object_ids`` :meth:`observation_of`."""
        if object_ids is not None:
            return self.observation_of(object_ids, pad)
        self._whole()
        return self._last[1]

    def rendered_truth(self) -> TruthFrame | None:
        """Privileged: the last frame :meth:`observe` (or a whole frame) rendered at the current pose,
        with its instance image (``None`` on a sparse frame), rendering nothing; ``None`` after an
        action not observed yet. What a recorder of the truth reads beside :meth:`observe`."""
        if self._last is None or self._last[0] != self._pose_key():
            return None
        return self._last[1]

    def observation_of(self, object_ids, pad: int = 0) -> TruthFrame:
        """Privileged (the ids come from the ground-truth handle): the current pose's frame cast only
        where ``object_ids`` may show, and ``pad`` pixels around (:func:`evaltool.sim.footprint.pixel_window`). At each cast
        pixel the depth (noise included) and the instance id equal the whole frame's; elsewhere depth
        is 0 and the id -1, and ``extras["partial"]`` is true. For a reader of those objects' pixels
        only (the visibility stand-in at a decision): a pixel left out cannot show one of them. The
        whole frame (:meth:`truth_frame`) when the last observation is not a sparse frame of
        this pose, or when the window holds more than :data:`WHOLE_SHARE` of the image."""
        last = self._last
        if last is None or last[0] != self._pose_key() or not last[1].extras.get("sparse") or self.render_rgb:
            return self.truth_frame()
        intr, T = self.preset.depth_intrinsics, last[1].T_world_camera
        want = self.renderer.window(intr, T, object_ids, pad).ravel()
        if want.mean() > WHOLE_SHARE:
            return self.truth_frame()
        cast, depth, ids = self._cast_window(want, T)
        return self._frame_of(depth.copy(), ids.copy(), T, last[2], {"partial": True, "cast_pixels": int(cast.sum())})

    def _frame_of(self, depth: np.ndarray, ids: np.ndarray, T: np.ndarray, rng, extra: dict) -> TruthFrame:
        """The observation of flat raw depth and ids of this pose, with the depth noise drawn from a
        copy of ``rng`` (the generator's state before this pose's draws; ``None``: clean depth)."""
        shape = (self.preset.depth_intrinsics.height, self.preset.depth_intrinsics.width)
        depth = depth.reshape(shape)
        if rng is not None:
            depth = self.noise.apply(depth, copy.deepcopy(rng))
        return self._observation(depth, T, None, ids.reshape(shape), extra)

    def _cast_window(self, want: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cast the pixels of ``want`` (flat bool) not cast yet at this pose; (cast, raw depth, ids),
        flat: this pose's buffers, which later casts fill further."""
        key, p = self._pose_key(), self.preset
        intr = p.depth_intrinsics
        if self._window is None or self._window[0] != key:
            n = intr.width * intr.height
            self._window = (key, np.zeros(n, dtype=bool), np.zeros(n, dtype=np.float32),
                            np.full(n, NO_OBJECT, dtype=np.int32))
        _, cast, depth, ids = self._window
        todo = np.flatnonzero(want & ~cast)
        if len(todo):
            depth[todo], ids[todo] = self.renderer.render_pixels(intr, T, todo, p.min_depth, p.max_depth)
            cast[todo] = True
        return cast, depth, ids

    def _whole_from_window(self, rng) -> None:
        """The whole frame of a pose whose window :meth:`observation_of` cast: the rest of its pixels,
        then the same noise draws as :meth:`_observe_full` (from ``rng``, the state before them)."""
        intr = self.preset.depth_intrinsics
        T = self._last[1].T_world_camera
        _, depth, ids = self._cast_window(np.ones(intr.width * intr.height, dtype=bool), T)
        self._window = None  # its buffers are the whole frame's now
        self._remember(self._frame_of(depth, ids, T, rng, {}), None)

    def _remember(self, frame: TruthFrame, rng) -> None:
        """``frame`` is the last one rendered at this pose (``rng``: the noise generator before its draws)."""
        self._last = (self._pose_key(), frame, rng, frame.public())

    def _pose_key(self) -> tuple[int, int]:
        """Which pose the last observation is of: (resets, records) change with every reset and action."""
        return self._resets, len(self._actions)

    def _observe_sparse(self) -> None:
        p, k = self.preset, self.frames.stride
        T = self.camera_pose()
        d_intr = p.depth_intrinsics
        r0 = self.frames.first_row(d_intr, T, self._height)
        sub, _, _ = self.renderer.render(d_intr, T, p.min_depth, p.max_depth, with_rgb=False, stride=k, row_start=r0,
                                         with_ids=False)
        depth = np.zeros((d_intr.height, d_intr.width), dtype=np.float32)
        depth[r0 * k :: k, ::k] = sub
        before = None
        extra = {"sparse": True, "frame_stride": k, "rows_from": r0 * k}
        if self._rng is not None:  # the full frame's draws (per pixel of the whole image), kept for it
            before = copy.deepcopy(self._rng)
            depth = self.noise.apply(depth, self._rng)
        else:  # noiseless: the depth is a function of the render's key (the map keeps its products by it)
            key = self.renderer.cached_key(d_intr, T, k, r0, p.min_depth, p.max_depth)
            if key is not None:
                extra["frame_key"] = key
        self._remember(self._observation(depth, T, None, None, extra), before)

    def _observe_full(self, rng) -> None:
        p = self.preset
        T = self.camera_pose()
        d_intr, c_intr = p.depth_intrinsics, p.rgb_intrinsics
        same = d_intr == c_intr
        depth, ids, rgb = self.renderer.render(d_intr, T, p.min_depth, p.max_depth, with_rgb=same and self.render_rgb)
        if not same and self.render_rgb:
            _, _, rgb = self.renderer.render(c_intr, T, p.min_depth, p.max_depth)
        if rng is not None:
            depth = self.noise.apply(depth, rng)
        self._remember(self._observation(depth, T, rgb, ids, {}), None)

    def _observation(self, depth, T, rgb, ids, extra: dict) -> TruthFrame:
        p = self.preset
        d_intr, c_intr = p.depth_intrinsics, p.rgb_intrinsics
        return TruthFrame(
            depth=depth,
            intrinsics=d_intr,
            T_world_camera=T,
            timestamp_ns=self.num_actions,
            rgb=rgb,
            agent_position=self.position,
            agent_heading=self._heading,
            instance_ids=ids,
            extras={
                "source": f"sim:{self.scene.scene_id}",
                "step": self.num_actions,
                "collided": self._collided,
                "rgb_intrinsics": c_intr,
                "pitch": self._pitch,
                **extra,
            },
        )

    # --- record ---------------------------------------------------------------------------------
    def distance_to_goal(self, points=None) -> np.ndarray:
        """Geodesic distance (m) to the nearest goal from ``points`` (default: every record)."""
        pts = np.asarray(self._positions if points is None else points, dtype=float).reshape(-1, 3)
        dists = [distances_to_goal(self.navmap, pts, g) for g in self.episode.goal_positions]
        return np.min(np.stack(dists), axis=0)

    def path_to_goal(self, start) -> np.ndarray:
        """Privileged: (N, 3) the shortest geodesic path from ``start`` to the goal nearest to it
        (the first of equally near ones; :func:`evaltool.sim.geodesic.shortest_path`)."""
        start = np.asarray(start, dtype=float).reshape(3)
        goal = min(self.episode.goal_positions, key=lambda g: float(distances_to_goal(self.navmap, start, g)[0]))
        return shortest_path(self.navmap, start, goal)

    def trajectory(self) -> Trajectory:
        """The recorded run: positions and headings (start + one per action), STOP flag, geodesic
        distance to goal per record; extras ``collisions`` (bool) and ``actions`` (int, -1 at start)."""
        if not self._started:
            raise SimulationError("trajectory() before reset()", record=self.episode.episode_id)
        return Trajectory(
            episode_id=str(self.episode.episode_id),
            positions=np.array(self._positions, dtype=float),
            stop_called=self._stopped,
            headings=np.array(self._headings, dtype=float),
            num_actions=self.num_actions,
            distance_to_goal=self.distance_to_goal(),
            extras={
                "collisions": np.array(self._collisions, dtype=bool),
                "actions": np.array(self._actions, dtype=np.int64),
            },
        )
