"""Read an episode log: the episode, the trajectory (never touching image chunks) and observations.

``recover=True`` reads a truncated or damaged log linearly and keeps every message before the damage
(a log whose summary reads but one of whose chunks does not decompress or fails its CRC included);
otherwise damage is one LogError naming the file, the topic and the time where reading stopped.
Every chunk read is checked against its CRC; :meth:`EpisodeLogReader.verify` reads them all
(:mod:`evaltool.logs.chunked_reader`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.observation import CameraIntrinsics, Observation, TruthFrame
from evaltool.data.trajectory import Trajectory
from evaltool.errors import LogError
from evaltool.io.values import as_points
from evaltool.logs import schemas as S
from evaltool.logs.chunked_reader import ChunkedLogReader
from evaltool.logs.protobuf import ImageDecoders
from evaltool.logs.records import episode_from_record
from evaltool.logs.transforms import make_T, quat_to_matrix
from evaltool.logs.truth import decode_instances, read_truth


@dataclass
class ReadStats:
    """What a reader did: images decoded (depth, RGB, BEV) and image bytes handed to decoders."""

    images_decoded: int = 0
    image_bytes: int = 0
    small_messages: int = 0


def depth_from_raw(encoding: str, width: int, height: int, step: int, data, *, where: str = "") -> np.ndarray:
    """(H, W) float32 metres from a RawImage payload: ``16UC1``/``mono16`` mm (0 invalid) or ``32FC1`` m."""
    if encoding in ("16UC1", "mono16"):
        dtype, scale = np.dtype("<u2"), 0.001
    elif encoding == "32FC1":
        dtype, scale = np.dtype("<f4"), None
    else:
        raise LogError(f"{where}unexpected depth encoding {encoding!r} (expected 16UC1, mono16 or 32FC1)")
    row = step // dtype.itemsize if step else width
    if row < width or len(data) < row * height * dtype.itemsize:
        raise LogError(f"{where}depth payload of {len(data)} bytes does not hold {height}x{width} {encoding} (step {step})")
    arr = np.frombuffer(data, dtype=dtype, count=row * height).reshape(height, row)[:, :width]
    if scale is None:
        return arr  # zero copy, read-only
    out = arr.astype(np.float32)
    out *= np.float32(scale)
    return out


def _intrinsics(msg: dict) -> CameraIntrinsics:
    K = msg["K"]
    return CameraIntrinsics(fx=K[0], fy=K[4], cx=K[2], cy=K[5], width=int(msg["width"]), height=int(msg["height"]))


class EpisodeLogReader(ChunkedLogReader):
    """Reader of one episode log (``.mcap``).

    ``official_decoder=True`` decodes every image with ``mcap_protobuf``'s DecoderFactory instead of the
    fast zero-copy parser (see :mod:`evaltool.logs.protobuf`; same results, for checks and benchmarks).
    """

    def __init__(self, path: str | Path, recover: bool = False, *, official_decoder: bool = False):
        self.stats = ReadStats()
        self._small_cache: dict[str, list[tuple[int, dict]]] = {}
        self._image_decoders: ImageDecoders | None = None
        self.official_decoder = official_decoder
        super().__init__(path, recover)

    def read_linearly(self, reason: str) -> None:
        super().read_linearly(reason)
        self._small_cache.clear()

    def _image_decoder(self, topic: str):
        """The decoder of an image topic, chosen from the topic's own schema record (:class:`ImageDecoders`)."""
        if self._recovered is not None:
            schema = self._recovered.schemas.get(topic)
        else:
            s = self._summary
            schema = next((s.schemas.get(ch.schema_id) for ch in s.channels.values() if ch.topic == topic), None)
        if schema is None:
            raise LogError(f"{topic}: the channel has no schema record", path=self.path)
        if self._image_decoders is None:
            self._image_decoders = ImageDecoders(official=self.official_decoder)
        return self._image_decoders.decoder(schema, self.path)

    def load(self, topics: Iterable[str]) -> None:
        """Read and cache the JSON messages of several small channels in one pass."""
        todo = [t for t in topics if t not in self._small_cache]
        if not todo:
            return
        out: dict[str, list[tuple[int, dict]]] = {t: [] for t in todo}
        for topic, t, data in self.iter_raw(todo):
            try:
                out[topic].append((t, json.loads(data)))
            except (ValueError, UnicodeDecodeError) as exc:
                raise LogError(f"{topic} at t={t} ns: malformed JSON message ({exc})", path=self.path) from None
            self.stats.small_messages += 1
        self._small_cache.update(out)

    def messages(self, topic: str) -> list[tuple[int, dict]]:
        """(log_time ns, decoded JSON) of a small channel, cached."""
        self.load([topic])
        return self._small_cache[topic]

    def _require(self, topic: str) -> list[tuple[int, dict]]:
        msgs = self.messages(topic)
        if not msgs:
            have = ", ".join(sorted(self.topics())) or "none"
            raise LogError(f"no messages on {topic} (topics in the log: {have})", path=self.path)
        return msgs

    # --- records ----------------------------------------------------------------------------------
    def episode(self) -> Episode:
        return episode_from_record(self._require(S.EPISODE.topic)[0][1], path=self.path)

    def steps(self) -> list[dict]:
        steps = [m for _, m in self._require(S.STEP.topic)]
        steps.sort(key=lambda m: m["step_index"])
        return steps

    def decisions(self) -> list[dict]:
        return [m for _, m in self.messages(S.DECISION.topic)]

    def visibility_truth(self):
        """The privileged per-frame visibility truth (:class:`evaltool.logs.truth.TruthTrack`), or ``None``."""
        return read_truth(self)

    def trajectory(self, episode_id: str | None = None) -> Trajectory:
        """Poses of the step channel as a Trajectory; reads no image chunk."""
        self.load(S.TRAJECTORY_TOPICS)
        steps = self.steps()
        eid = episode_id if episode_id is not None else self.episode().episode_id
        idx = [s["step_index"] for s in steps]
        if len(set(idx)) != len(idx):
            raise LogError(f"{S.STEP.topic}: repeated step_index values", path=self.path)
        positions = as_points([s["position"] for s in steps], path=self.path, record=f"episode {eid}",
                              what=f"{S.STEP.topic} position")  # finite, in range, no booleans
        headings = None
        if all(s.get("heading") is not None for s in steps):
            headings = np.array([s["heading"] for s in steps], dtype=float)
        dist = None
        if all(s.get("distance_to_goal") is not None for s in steps):
            dist = np.array([s["distance_to_goal"] for s in steps], dtype=float)
        return Trajectory(
            episode_id=str(eid),
            positions=positions,
            stop_called=bool(steps[-1].get("stop")),
            headings=headings,
            num_actions=len(steps) - 1,
            distance_to_goal=dist,
            extras={"timestamp_ns": np.array([S.from_foxglove_time(s["timestamp"]) for s in steps], dtype=np.int64),
                    # an imported robot log records poses, not actions: its steps are not the agent's actions
                    "action_logged": np.array([s.get("action") is not None for s in steps], dtype=bool)},
        )

    # --- observations -----------------------------------------------------------------------------
    def observations(self, decode_rgb: bool = True, instances: bool = False) -> Iterator[Observation]:
        """Every logged frame as an Observation (depth float32 metres, read-only views where possible);
        ``instances``: privileged frames (:class:`~evaltool.data.observation.TruthFrame`) with the
        instance image of ``/truth/instances`` where logged (``None`` where not)."""
        if decode_rgb:
            import cv2  # noqa: F401 - the logs extra: missing, it fails before the first frame

        frames = _FrameContext(self)
        topics = [S.DEPTH.topic] + ([S.RGB.topic] if decode_rgb else []) + ([S.TRUTH_INSTANCES.topic] if instances else [])
        pending_rgb: tuple[int, np.ndarray] | None = None
        pending_ids: tuple[int, np.ndarray] | None = None
        decoders: dict[str, Any] = {}
        for topic, t, data in self.iter_raw(topics):
            decode = decoders.get(topic)
            if decode is None:
                decode = decoders[topic] = self._image_decoder(topic)
            where = f"{topic} at t={t} ns: "
            if topic == S.TRUTH_INSTANCES.topic:
                pending_ids = (t, decode_instances(decode(data, where)))
                self.stats.images_decoded += 1
            elif topic == S.RGB.topic:
                pending_rgb = (t, self._decode_rgb(decode(data, where), topic, t))
            else:
                depth = self._decode_depth(decode(data, where), where, frames)
                rgb = pending_rgb[1] if pending_rgb is not None and pending_rgb[0] == t else None
                ids = pending_ids[1] if pending_ids is not None and pending_ids[0] == t else None
                pending_rgb = pending_ids = None
                obs = frames.observation(t, depth, rgb, where)
                yield TruthFrame.of(obs, ids) if instances else obs

    def _decode_rgb(self, img, topic: str, t: int) -> np.ndarray:
        """(H, W, 3) RGB of a decoded CompressedImage."""
        import cv2

        payload = img.data  # read once (the official decoder's messages copy on every access)
        bgr = cv2.imdecode(np.frombuffer(payload, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise LogError(f"{topic} at t={t} ns: undecodable {img.format} image", path=self.path)
        self.stats.images_decoded += 1
        self.stats.image_bytes += len(payload)
        return bgr[..., ::-1]

    def _decode_depth(self, raw, where: str, frames: _FrameContext) -> np.ndarray:
        """(H, W) float32 metres of a decoded RawImage (a log without depth calibration is an error)."""
        if not frames.cal:
            self._require(S.DEPTH_CALIBRATION.topic)
        try:
            payload = raw.data
            depth = depth_from_raw(raw.encoding, raw.width, raw.height, raw.step, payload, where=where)
        except LogError as exc:
            raise LogError(exc.message, path=self.path) from None
        self.stats.images_decoded += 1
        self.stats.image_bytes += len(payload)
        return depth


class _FrameContext:
    """What a logged frame's Observation takes from the small channels, by time: the camera pose, the
    depth and RGB calibrations and the agent's step."""

    def __init__(self, reader: EpisodeLogReader):
        reader.load([S.TF.topic, S.DEPTH_CALIBRATION.topic, S.RGB_CALIBRATION.topic, S.STEP.topic])
        self.path = reader.path
        self.cam_t, self.cam_T = _camera_poses(reader.messages(S.TF.topic))
        self.cal = [(t, _intrinsics(m)) for t, m in reader.messages(S.DEPTH_CALIBRATION.topic)]
        self.rgb_cal = [(t, _intrinsics(m)) for t, m in reader.messages(S.RGB_CALIBRATION.topic)]
        self.steps = reader.messages(S.STEP.topic)
        self.step_t = np.array([t for t, _ in self.steps], dtype=np.int64)
        self.cal_t = np.array([t for t, _ in self.cal], dtype=np.int64)
        self.rgb_t = np.array([t for t, _ in self.rgb_cal], dtype=np.int64)

    def observation(self, t: int, depth: np.ndarray, rgb: np.ndarray | None, where: str) -> Observation:
        k = int(np.searchsorted(self.cam_t, t, side="right")) - 1
        if k < 0:
            raise LogError(f"{where}no camera pose ({S.TF.topic} {S.WORLD_FRAME}->{S.CAMERA_FRAME}) at or before this frame", path=self.path)
        intr = self.cal[max(int(np.searchsorted(self.cal_t, t, side="right")) - 1, 0)][1]
        extras: dict[str, Any] = {"source": f"replay:{self.path.name}"}
        if rgb is not None and self.rgb_cal:
            r_intr = self.rgb_cal[max(int(np.searchsorted(self.rgb_t, t, side="right")) - 1, 0)][1]
            if r_intr != intr:
                extras["rgb_intrinsics"] = r_intr
        pos = heading = None
        j = int(np.searchsorted(self.step_t, t, side="right")) - 1
        if j >= 0:
            step = self.steps[j][1]
            pos = np.asarray(step["position"], dtype=float)
            heading = step.get("heading")
            extras["step_index"] = step["step_index"]
        return Observation(depth=depth, intrinsics=intr, T_world_camera=self.cam_T[k], timestamp_ns=int(t), rgb=rgb,
                           agent_position=pos, agent_heading=heading, extras=extras)


def _camera_poses(tf: list[tuple[int, dict]]) -> tuple[np.ndarray, np.ndarray]:
    """(times, (N, 4, 4) world -> camera poses) of the transform channel's camera messages."""
    rows = [(t, m) for t, m in tf if m["child_frame_id"] == S.CAMERA_FRAME]
    times = np.array([t for t, _ in rows], dtype=np.int64)
    if not rows:
        return times, np.zeros((0, 4, 4))
    q = np.array([[m["rotation"][k] for k in "xyzw"] for _, m in rows], dtype=float)
    p = np.array([[m["translation"][k] for k in "xyz"] for _, m in rows], dtype=float)
    return times, make_T(quat_to_matrix(q), p)
