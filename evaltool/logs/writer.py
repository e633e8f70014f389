"""Write one episode log (``.mcap``): Foxglove well-known schemas where one exists, ours otherwise.

The records of an episode (steps, transforms, camera frames, decisions, triggers, ...) as messages; how
they are chunked and flushed so a killed writer leaves a readable log is :mod:`evaltool.logs.chunks`.
Every ``LogConfig.flush_every_steps`` steps the pending chunks are written and handed to the operating
system, so a writer killed with ``kill -9`` leaves a log whose first part (all but the last few steps)
``--recover`` reads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import heading_to_quaternion
from evaltool.errors import ConfigError, LogError
from evaltool.logs import schemas as S
from evaltool.logs.chunks import ChunkedLogWriter
from evaltool.logs.protobuf import encode_compressed_image, encode_raw_image
from evaltool.logs.records import episode_record
from evaltool.logs.transforms import T_HABITAT_FROM_ROS, matrix_to_quat

DEPTH_ENCODINGS = ("16UC1", "32FC1")
RGB_FORMATS = ("jpeg", "png")
COMPRESSIONS = ("zstd", "lz4", "none")


@dataclass(frozen=True)
class LogConfig:
    """How an episode log is written.

    Attributes:
        compression: chunk compression, ``zstd`` (smaller) or ``lz4`` (faster) or ``none``.
        chunk_size_bytes: uncompressed bytes after which an image chunk is closed (bytes).
        small_batch_bytes: buffered bytes of small (non-image) messages after which they are written
            as their own chunk(s) (bytes); a crash loses at most this much of the small channels.
        depth_encoding: ``16UC1`` (uint16 millimetres, 0 = invalid, 1 mm quantization, max 65.535 m)
            or ``32FC1`` (float32 metres, exact).
        rgb_format: ``jpeg`` (lossy, small) or ``png`` (lossless).
        jpeg_quality: JPEG quality (0-100, unitless).
        metadata: extra key/value strings for the log's ``evaltool`` metadata record (e.g. stand-ins).
        flush_every_steps: steps after which the buffered small messages and the pending image chunk
            are written and flushed to the operating system (count; 0: only when a buffer is full): a
            killed writer loses at most this many steps.
    """

    compression: str = "zstd"
    chunk_size_bytes: int = 4 << 20
    small_batch_bytes: int = 256 << 10
    depth_encoding: str = "16UC1"
    rgb_format: str = "jpeg"
    jpeg_quality: int = 90
    metadata: dict[str, str] = field(default_factory=dict)
    flush_every_steps: int = 16

    def __post_init__(self):
        if isinstance(self.flush_every_steps, bool) or not isinstance(self.flush_every_steps, int) or self.flush_every_steps < 0:
            raise ConfigError(f"log config: flush_every_steps must be a step count >= 0, got {self.flush_every_steps!r}")
        for name, value, allowed in (
            ("compression", self.compression, COMPRESSIONS),
            ("depth_encoding", self.depth_encoding, DEPTH_ENCODINGS),
            ("rgb_format", self.rgb_format, RGB_FORMATS),
        ):
            if value not in allowed:
                raise ConfigError(f"log config: {name} must be one of {', '.join(allowed)}, got {value!r}")


def _vec(v) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q) -> dict[str, float]:
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def _opt_float(v) -> float | None:
    return None if v is None else float(v)


def depth_to_16uc1(depth: np.ndarray) -> np.ndarray:
    """float metres -> uint16 millimetres (little endian); invalid (<= 0, NaN, inf) -> 0, clipped at 65535."""
    d = np.asarray(depth, dtype=np.float32)
    mm = np.rint(np.where(np.isfinite(d) & (d > 0), d, 0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype("<u2")


def calibration_message(t_ns: int, intr: CameraIntrinsics, frame_id: str) -> dict[str, Any]:
    K = intr.K
    P = np.hstack([K, np.zeros((3, 1))])
    return {
        "timestamp": S.foxglove_time(t_ns),
        "frame_id": frame_id,
        "width": int(intr.width),
        "height": int(intr.height),
        "distortion_model": "plumb_bob",
        "D": [0.0] * 5,
        "K": K.reshape(-1).tolist(),
        "R": np.eye(3).reshape(-1).tolist(),
        "P": P.reshape(-1).tolist(),
    }


#: the most poses an ``/agent/path`` message keeps besides the current one (the path is thinned beyond)
PATH_POSES = 256


class EpisodeLogWriter(ChunkedLogWriter):
    """Writes one episode to an MCAP file; use as a context manager or call :meth:`close`.

    Times are integer nanoseconds (``t_ns``); positions metres in the Habitat world frame (y up).
    """

    def __init__(self, path: str | Path, config: LogConfig | None = None, *, compression: str | None = None):
        cfg = config or LogConfig()
        if compression is not None:
            cfg = LogConfig(**{**cfg.__dict__, "compression": compression})
        self.config = cfg
        meta = {"schema_version": str(S.LOG_SCHEMA_VERSION), "depth_encoding": cfg.depth_encoding, **cfg.metadata}
        super().__init__(path, compression=cfg.compression, chunk_size_bytes=cfg.chunk_size_bytes,
                         small_batch_bytes=cfg.small_batch_bytes, metadata=meta)
        self._last_calibration: dict[str, CameraIntrinsics] = {}
        self._path_poses: list[str] = []  # JSON of every _path_stride-th step's pose, for /agent/path
        self._path_stride = 1
        self._steps = 0

    # --- records ----------------------------------------------------------------------------------
    def write_episode(self, episode: Episode, t_ns: int = 0) -> None:
        """The episode record (instruction, goals, split, scene, reference path, gt locations)."""
        self._write_small(S.EPISODE, t_ns, episode_record(episode))
        # z-up display frame for Foxglove's 3-D panel: map (ROS) -> world (Habitat)
        T = np.linalg.inv(T_HABITAT_FROM_ROS)
        self.write_transform(t_ns, S.ROS_MAP_FRAME, S.WORLD_FRAME, T)
        self.checkpoint()

    def write_transform(self, t_ns: int, parent: str, child: str, T: np.ndarray) -> None:
        """A ``foxglove.FrameTransform``: pose of ``child`` in ``parent`` (4x4)."""
        T = np.asarray(T, dtype=float)
        msg = {
            "timestamp": S.foxglove_time(t_ns),
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": _vec(T[:3, 3]),
            "rotation": _quat(matrix_to_quat(T[:3, :3])),
        }
        self._write_small(S.TF, t_ns, msg)

    def write_step(
        self,
        t_ns: int,
        step_index: int,
        position,
        heading: float | None,
        action: str | None = None,
        stop: bool = False,
        distance_to_goal: float | None = None,
    ) -> None:
        """One step record (the start pose is step 0), its ``world -> base`` transform and the path so far."""
        pos = [float(v) for v in np.asarray(position, dtype=float).reshape(3)]
        self._write_small(
            S.STEP,
            t_ns,
            {
                "timestamp": S.foxglove_time(t_ns),
                "step_index": int(step_index),
                "position": pos,
                "heading": _opt_float(heading),
                "action": None if action is None else str(action),
                "stop": bool(stop),
                "distance_to_goal": _opt_float(distance_to_goal),
            },
        )
        if heading is not None:
            # base frame: the Habitat agent body (y up, facing -z), rotated by the heading about +y
            q = heading_to_quaternion(float(heading))
            msg = {
                "timestamp": S.foxglove_time(t_ns),
                "parent_frame_id": S.WORLD_FRAME,
                "child_frame_id": S.BASE_FRAME,
                "translation": _vec(pos),
                "rotation": _quat(q),
            }
            self._write_small(S.TF, t_ns, msg)
        self._write_path(t_ns, pos, heading)
        self._steps += 1
        if self.config.flush_every_steps and self._steps % self.config.flush_every_steps == 0:
            self.checkpoint()

    def _write_path(self, t_ns: int, pos: list[float], heading: float | None) -> None:
        """``/agent/path``: a ``foxglove.PosesInFrame`` of the path so far (``world`` frame), in the large
        chunks, of at most ``PATH_POSES + 1`` poses: every ``stride``-th step's pose and the current one,
        the stride doubling whenever the kept poses would pass ``PATH_POSES`` (so the log grows linearly
        with the episode, and consecutive messages share all but their last pose). Every step's exact
        pose is in ``/agent/step``. Each pose's JSON is made once."""
        q = (0.0, 0.0, 0.0, 1.0) if heading is None else heading_to_quaternion(float(heading))
        pose = json.dumps({"position": _vec(pos), "orientation": _quat(q)}, separators=(",", ":"), allow_nan=False)
        step = self._steps  # this step's index among the steps written (write_step counts it after this)
        if step % self._path_stride == 0:
            self._path_poses.append(pose)
            if len(self._path_poses) > PATH_POSES:  # keep every other one: steps 0, 2s, 4s, ...
                self._path_poses = self._path_poses[::2]
                self._path_stride *= 2
        kept = self._path_poses if step % self._path_stride == 0 else [*self._path_poses, pose]
        head = json.dumps({"timestamp": S.foxglove_time(t_ns), "frame_id": S.WORLD_FRAME}, separators=(",", ":"))
        data = f'{head[:-1]},"poses":[{",".join(kept)}]}}'.encode()
        self._write_image(S.PATH, t_ns, data)

    def write_calibration(self, t_ns: int, intr: CameraIntrinsics, *, rgb: bool = False) -> None:
        ch = S.RGB_CALIBRATION if rgb else S.DEPTH_CALIBRATION
        frame = "camera_rgb" if rgb else S.CAMERA_FRAME
        self._write_small(ch, t_ns, calibration_message(t_ns, intr, frame))
        self._last_calibration[ch.topic] = intr

    def write_observation(self, obs: Observation, t_ns: int | None = None) -> None:
        """Depth (RawImage), RGB (CompressedImage), calibration when it changes, and the camera transform.

        ``obs.extras["rgb_intrinsics"]`` (a CameraIntrinsics) marks RGB that is not registered to depth.
        """
        import cv2

        t = int(obs.timestamp_ns if t_ns is None else t_ns)
        intr = obs.intrinsics
        if self._last_calibration.get(S.DEPTH_CALIBRATION.topic) != intr:
            self.write_calibration(t, intr)
        self.write_transform(t, S.WORLD_FRAME, S.CAMERA_FRAME, obs.T_world_camera)
        if obs.rgb is not None:
            rgb_intr = obs.extras.get("rgb_intrinsics") or intr
            if self._last_calibration.get(S.RGB_CALIBRATION.topic) != rgb_intr:
                self.write_calibration(t, rgb_intr, rgb=True)
            bgr = np.ascontiguousarray(np.asarray(obs.rgb, dtype=np.uint8)[..., ::-1])
            if self.config.rgb_format == "jpeg":
                ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(self.config.jpeg_quality)])
            else:
                ok, buf = cv2.imencode(".png", bgr)
            if not ok:
                raise LogError(f"/camera/rgb: could not encode the image at t={t} ns", path=self.path)
            self._write_image(S.RGB, t, encode_compressed_image(t, "camera_rgb", self.config.rgb_format, buf.tobytes()))
        depth = np.asarray(obs.depth)
        if depth.ndim != 2:
            raise LogError(f"/camera/depth: expected an (H, W) depth image, got shape {depth.shape}", path=self.path)
        if self.config.depth_encoding == "16UC1":
            raw = depth_to_16uc1(depth)
        else:
            raw = np.ascontiguousarray(depth, dtype="<f4")
        h, w = raw.shape
        msg = encode_raw_image(t, S.CAMERA_FRAME, w, h, self.config.depth_encoding, w * raw.itemsize, raw)
        self._write_image(S.DEPTH, t, msg)

    def write_bev(self, t_ns: int, image_rgb: np.ndarray) -> None:
        """The BEV render shown to the decision maker, as a PNG CompressedImage."""
        import cv2

        ok, buf = cv2.imencode(".png", np.ascontiguousarray(np.asarray(image_rgb, dtype=np.uint8)[..., ::-1]))
        if not ok:
            raise LogError(f"/agent/bev: could not encode the image at t={t_ns} ns", path=self.path)
        self._write_image(S.BEV, t_ns, encode_compressed_image(t_ns, "bev", "png", buf.tobytes()))

    def write_landmarks(self, t_ns: int, entries: list[dict[str, Any]]) -> None:
        """Landmark memory M_S as a ``foxglove.SceneUpdate``: one entity per entry.

        Each entry: ``id``, ``label``, ``center`` (3, m) and optionally ``extents`` (3, m) and ``count``.
        """
        ts = S.foxglove_time(t_ns)
        entities = []
        for e in entries:
            center = np.asarray(e["center"], dtype=float)
            size = np.asarray(e.get("extents") if e.get("extents") is not None else (0.3, 0.3, 0.3), dtype=float)
            pose = {"position": _vec(center), "orientation": _quat((0, 0, 0, 1))}
            color = {"r": 1.0, "g": 0.6, "b": 0.1, "a": 0.6}
            ent: dict[str, Any] = {
                "timestamp": ts,
                "frame_id": S.WORLD_FRAME,
                "id": str(e["id"]),
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": False,
                "metadata": [{"key": "label", "value": str(e["label"])}, {"key": "count", "value": str(e.get("count", 1))}],
                **{name: [] for name in S._ENTITY_ARRAYS},
            }
            ent["cubes"] = [{"pose": pose, "size": _vec(size), "color": color}]
            ent["texts"] = [
                {"pose": pose, "billboard": True, "font_size": 14.0, "scale_invariant": True, "color": color, "text": str(e["label"])}
            ]
            entities.append(ent)
        self._write_small(S.LANDMARKS, t_ns, {"deletions": [{"timestamp": ts, "type": 1, "id": ""}], "entities": entities})

    def write_candidates(self, t_ns: int, step_index: int, candidates: list[dict[str, Any]]) -> None:
        """Candidates ``[{id, kind ("frontier" | "local"), position (3, m)}]``."""
        cands = [{"id": c["id"], "kind": str(c["kind"]), "position": [float(v) for v in c["position"]]} for c in candidates]
        self._write_small(S.CANDIDATES, t_ns, {"timestamp": S.foxglove_time(t_ns), "step_index": int(step_index), "candidates": cands})

    def write_decision(
        self,
        t_ns: int,
        step_index: int,
        candidate_id: int | str | None,
        rationale: str = "",
        *,
        cache_key: str | None = None,
        target=None,
        subinstruction_complete: bool = False,
        stop: bool = False,
        decision_maker: str = "",
    ) -> None:
        """One decision: the chosen candidate, the VLM rationale and its cache key."""
        self._write_small(
            S.DECISION,
            t_ns,
            {
                "timestamp": S.foxglove_time(t_ns),
                "step_index": int(step_index),
                "candidate_id": candidate_id,
                "target": None if target is None else [float(v) for v in target],
                "rationale": str(rationale),
                "cache_key": cache_key,
                "subinstruction_complete": bool(subinstruction_complete),
                "stop": bool(stop),
                "decision_maker": str(decision_maker),
            },
        )

    def write_progress(self, t_ns: int, step_index: int, active_index: int, completed, query=()) -> None:
        msg = {
            "timestamp": S.foxglove_time(t_ns),
            "step_index": int(step_index),
            "active_index": int(active_index),
            "completed": [bool(c) for c in completed],
            "query": [str(q) for q in query],
        }
        self._write_small(S.PROGRESS, t_ns, msg)

    def write_trigger(self, t_ns: int, step_index: int, trigger: str, fired: bool, query=(), reason: str = "", *,
                      decision: int | None = None, active=(), judged=(), visible=None, relevant=None,
                      relevant_unlocalized=None, lookahead=(), prompted=None) -> None:
        """One evaluation of the trigger at a decision. ``visible`` / ``relevant`` /
        ``relevant_unlocalized`` (object ids, ``None`` without ground truth) are what trigger precision /
        recall (the paper's, and the per-decision variant) are recomputed from."""
        msg = {
            "timestamp": S.foxglove_time(t_ns),
            "step_index": int(step_index),
            "decision": None if decision is None else int(decision),
            "trigger": str(trigger),
            "fired": bool(fired),
            "query": [str(q) for q in query],
            "active": [str(q) for q in active],
            "judged": [str(q) for q in judged],
            "visible": None if visible is None else [int(v) for v in visible],
            "relevant": None if relevant is None else [int(v) for v in relevant],
            "relevant_unlocalized": None if relevant_unlocalized is None else [int(v) for v in relevant_unlocalized],
            "prompted": None if prompted is None else [int(v) for v in prompted],
            "lookahead": [str(q) for q in lookahead],
            "reason": str(reason),
        }
        self._write_small(S.TRIGGER, t_ns, msg)

    def write_segmentation(
        self, t_ns: int, step_index: int, segmenter: str, query, pixels: int, masks: int, seconds: float,
        *, entries: list[dict[str, Any]] | None = None,
    ) -> None:
        """One segmenter call; ``entries``: the memory entries it created or updated (their new state:
        ``id``, ``label``, ``center`` (3, m), ``count``, ``reliable``), from which localization error is
        recomputed."""
        msg = {
            "timestamp": S.foxglove_time(t_ns),
            "step_index": int(step_index),
            "segmenter": str(segmenter),
            "query": [str(q) for q in query],
            "pixels": int(pixels),
            "masks": int(masks),
            "seconds": float(seconds),
            "entries": [{"id": int(e["id"]), "label": str(e["label"]), "center": [float(v) for v in e["center"]],
                         "count": int(e.get("count", 1)), "reliable": bool(e.get("reliable", False))}
                        for e in entries or ()],
        }
        self._write_small(S.SEGMENTATION, t_ns, msg)
