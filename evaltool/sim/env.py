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

import math

import numpy as np

from evaltool.data.actions import Action
from evaltool.data.episode import Episode
from evaltool.data.observation import Observation, TruthFrame
from evaltool.data.pose import camera_pose_habitat, quaternion_to_heading, wrap_angle
from evaltool.data.trajectory import Trajectory
from evaltool.errors import SimulationError
from evaltool.scenes.scene import Scene
from evaltool.sim.camera import SimCamera
from evaltool.sim.driver import drive_to
from evaltool.sim.geodesic import distances_to_goal, shortest_path
from evaltool.sim.motion import try_move
from evaltool.sim.navigable import NavigableMap, compute_navigable_map
from evaltool.sim.presets import SimPreset, get_preset
from evaltool.sim.render import DepthNoise, Renderer
from evaltool.sim.sparse import SparseFrames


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
        self._started = False
        self._resets = 0
        self.camera = SimCamera(self)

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
        self._started = True
        self._resets += 1
        self.camera.reset()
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

    # --- sensing (the cameras: evaltool.sim.camera) ---------------------------------------------
    def camera_pose(self) -> np.ndarray:
        eye = self.position + np.array([0.0, self.preset.camera_height, 0.0])
        return camera_pose_habitat(eye, self._heading, self._pitch)

    @property
    def pose_key(self) -> tuple[int, int]:
        """Which pose the agent is at: (resets, records), changed by every reset and action."""
        return self._resets, len(self._actions)

    def frame_extras(self) -> dict:
        """What every frame of the current pose carries beside its images."""
        return {"source": f"sim:{self.scene.scene_id}", "step": self.num_actions, "collided": self._collided,
                "rgb_intrinsics": self.preset.rgb_intrinsics, "pitch": self._pitch}

    def observe(self) -> Observation:
        """Render the current view: depth at the depth camera, RGB at the RGB camera (with sparse
        ``frames``: a sparse frame, see the class doc); the instance image stays here
        (:meth:`truth_frame`)."""
        return self.camera.observe()

    def full_observation(self) -> Observation:
        """The whole frame of the current pose (:meth:`SimCamera.full_observation`)."""
        return self.camera.full_observation()

    def truth_frame(self, object_ids=None, pad: int = 0) -> TruthFrame:
        """Privileged: the current pose's frame with its instance image (:meth:`SimCamera.truth_frame`)."""
        return self.camera.truth_frame(object_ids, pad)

    def rendered_truth(self) -> TruthFrame | None:
        """Privileged: the last frame rendered at the current pose (:meth:`SimCamera.rendered_truth`)."""
        return self.camera.rendered_truth()

    def observation_of(self, object_ids, pad: int = 0) -> TruthFrame:
        """Privileged: the current pose's frame cast only where ``object_ids`` may show
        (:meth:`SimCamera.observation_of`)."""
        return self.camera.observation_of(object_ids, pad)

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
