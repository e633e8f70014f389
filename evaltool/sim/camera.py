"""The simulator's cameras in one episode: the frames :class:`~evaltool.sim.env.SimEnv` gives.

Whole frames (depth, RGB, the instance image), sparse frames (every k-th depth pixel, rows an agent
ignores left out: :class:`~evaltool.sim.sparse.SparseFrames`), the same pose's whole frame rendered on
demand with the same depth-noise draws, and privileged frames cast only where some objects may show
(pixel windows). The instance image of a frame stays here: an :class:`Observation` has none, the
privileged :class:`TruthFrame` reaches components only through the ground-truth handle.
"""

from __future__ import annotations

import copy

import numpy as np

from evaltool.data.observation import Observation, TruthFrame
from evaltool.scenes.scene import NO_OBJECT

#: :meth:`SimCamera.observation_of` renders the whole frame when its window holds more of the image than this
WHOLE_SHARE = 0.6


class SimCamera:
    """The cameras of ``env`` (its preset, renderer, depth noise, ``render_rgb`` and ``frames``), at the
    agent's pose; the last frame rendered at a pose is kept until the agent acts."""

    def __init__(self, env):
        self.env = env
        self._rng = None
        # (pose key, truth frame, noise generator before its draws, its public observation)
        self._last: tuple | None = None
        self._window: tuple | None = None  # (pose key, cast (flat bool), raw depth, ids) of observation_of

    def reset(self) -> None:
        """A new start: the depth noise seeded again (``noise.seed``), nothing rendered yet."""
        self._rng = self.env.noise.generator() if self.env.noise is not None else None
        self._last = None

    def observe(self) -> Observation:
        """Render the current view: depth at the depth camera, RGB at the RGB camera (with sparse
        ``frames``: a sparse frame, see the class doc); the instance image stays here
        (:meth:`truth_frame`)."""
        if self.env.frames.sparse:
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
        if self._last is not None and self._last[0] == self.env.pose_key:
            frame, rng = self._last[1], self._last[2]
            if not frame.extras.get("sparse"):
                return
            if self._window is not None and self._window[0] == self.env.pose_key:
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
        if self._last is None or self._last[0] != self.env.pose_key:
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
        if last is None or last[0] != self.env.pose_key or not last[1].extras.get("sparse") or self.env.render_rgb:
            return self.truth_frame()
        intr, T = self.env.preset.depth_intrinsics, last[1].T_world_camera
        want = self.env.renderer.window(intr, T, object_ids, pad).ravel()
        if want.mean() > WHOLE_SHARE:
            return self.truth_frame()
        cast, depth, ids = self._cast_window(want, T)
        return self._frame_of(depth.copy(), ids.copy(), T, last[2], {"partial": True, "cast_pixels": int(cast.sum())})

    def _frame_of(self, depth: np.ndarray, ids: np.ndarray, T: np.ndarray, rng, extra: dict) -> TruthFrame:
        """The observation of flat raw depth and ids of this pose, with the depth noise drawn from a
        copy of ``rng`` (the generator's state before this pose's draws; ``None``: clean depth)."""
        shape = (self.env.preset.depth_intrinsics.height, self.env.preset.depth_intrinsics.width)
        depth = depth.reshape(shape)
        if rng is not None:
            depth = self.env.noise.apply(depth, copy.deepcopy(rng))
        return self._observation(depth, T, None, ids.reshape(shape), extra)

    def _cast_window(self, want: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cast the pixels of ``want`` (flat bool) not cast yet at this pose; (cast, raw depth, ids),
        flat: this pose's buffers, which later casts fill further."""
        key, p = self.env.pose_key, self.env.preset
        intr = p.depth_intrinsics
        if self._window is None or self._window[0] != key:
            n = intr.width * intr.height
            self._window = (key, np.zeros(n, dtype=bool), np.zeros(n, dtype=np.float32),
                            np.full(n, NO_OBJECT, dtype=np.int32))
        _, cast, depth, ids = self._window
        todo = np.flatnonzero(want & ~cast)
        if len(todo):
            depth[todo], ids[todo] = self.env.renderer.render_pixels(intr, T, todo, p.min_depth, p.max_depth)
            cast[todo] = True
        return cast, depth, ids

    def _whole_from_window(self, rng) -> None:
        """The whole frame of a pose whose window :meth:`observation_of` cast: the rest of its pixels,
        then the same noise draws as :meth:`_observe_full` (from ``rng``, the state before them)."""
        intr = self.env.preset.depth_intrinsics
        T = self._last[1].T_world_camera
        _, depth, ids = self._cast_window(np.ones(intr.width * intr.height, dtype=bool), T)
        self._window = None  # its buffers are the whole frame's now
        self._remember(self._frame_of(depth, ids, T, rng, {}), None)

    def _remember(self, frame: TruthFrame, rng) -> None:
        """``frame`` is the last one rendered at this pose (``rng``: the noise generator before its draws)."""
        self._last = (self.env.pose_key, frame, rng, frame.public())

    def _observe_sparse(self) -> None:
        p, k = self.env.preset, self.env.frames.stride
        T = self.env.camera_pose()
        d_intr = p.depth_intrinsics
        r0 = self.env.frames.first_row(d_intr, T, float(self.env.position[1]))
        sub, _, _ = self.env.renderer.render(d_intr, T, p.min_depth, p.max_depth, with_rgb=False, stride=k, row_start=r0,
                                         with_ids=False)
        depth = np.zeros((d_intr.height, d_intr.width), dtype=np.float32)
        depth[r0 * k :: k, ::k] = sub
        before = None
        extra = {"sparse": True, "frame_stride": k, "rows_from": r0 * k}
        if self._rng is not None:  # the full frame's draws (per pixel of the whole image), kept for it
            before = copy.deepcopy(self._rng)
            depth = self.env.noise.apply(depth, self._rng)
        else:  # noiseless: the depth is a function of the render's key (the map keeps its products by it)
            key = self.env.renderer.cached_key(d_intr, T, k, r0, p.min_depth, p.max_depth)
            if key is not None:
                extra["frame_key"] = key
        self._remember(self._observation(depth, T, None, None, extra), before)

    def _observe_full(self, rng) -> None:
        p = self.env.preset
        T = self.env.camera_pose()
        d_intr, c_intr = p.depth_intrinsics, p.rgb_intrinsics
        same = d_intr == c_intr
        depth, ids, rgb = self.env.renderer.render(d_intr, T, p.min_depth, p.max_depth, with_rgb=same and self.env.render_rgb)
        if not same and self.env.render_rgb:
            _, _, rgb = self.env.renderer.render(c_intr, T, p.min_depth, p.max_depth)
        if rng is not None:
            depth = self.env.noise.apply(depth, rng)
        self._remember(self._observation(depth, T, rgb, ids, {}), None)

    def _observation(self, depth, T, rgb, ids, extra: dict) -> TruthFrame:
        env = self.env
        return TruthFrame(depth=depth, intrinsics=env.preset.depth_intrinsics, T_world_camera=T,
                          timestamp_ns=env.num_actions, rgb=rgb, agent_position=env.position,
                          agent_heading=env.heading, instance_ids=ids, extras={**env.frame_extras(), **extra})
