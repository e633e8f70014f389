"""Read an episode log: the episode, the trajectory (never touching image chunks) and observations.

``recover=True`` reads a truncated or damaged log linearly and keeps every message before the damage
(a log whose summary reads but one of whose chunks does not decompress or fails its CRC included);
otherwise damage is one LogError naming the file, the topic and the time where reading stopped.
Every chunk read is checked against its CRC; :meth:`EpisodeLogReader.verify` reads them all.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaltool.data.episode import Episode
from evaltool.data.observation import CameraIntrinsics, Observation, TruthFrame
from evaltool.data.trajectory import Trajectory
from evaltool.errors import LogError
from evaltool.io.values import as_points
from evaltool.logs import schemas as S
from evaltool.logs.protobuf import ImageDecoders
from evaltool.logs.records import episode_from_record
from evaltool.logs.transforms import make_T, quat_to_matrix


def _damage_errors() -> tuple[type[BaseException], ...]:
    from mcap.exceptions import McapError

    errs: list[type[BaseException]] = [McapError, struct.error, EOFError, ValueError, RuntimeError, OSError]
    try:
        import zstandard

        errs.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap pulls zstandard in
        pass
    return tuple(errs)


@dataclass
class ReadStats:
    """What a reader did: images decoded (depth, RGB, BEV) and image bytes handed to decoders."""

    images_decoded: int = 0
    image_bytes: int = 0
    small_messages: int = 0


@dataclass(frozen=True)
class ChunkPlan:
    """The chunks a query on some topics must decompress (from the chunk index)."""

    chunks: int
    compressed_bytes: int
    uncompressed_bytes: int
    image_chunks: int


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


@dataclass
class _Recovered:
    """Messages of a damaged log read linearly up to the damage."""

    topics: dict[int, tuple[str, str]] = field(default_factory=dict)  # channel id -> (topic, schema name)
    schemas: dict[str, Any] = field(default_factory=dict)  # topic -> its mcap Schema record
    messages: list[tuple[str, int, bytes]] = field(default_factory=list)
    damage: str = ""


class EpisodeLogReader:
    """Reader of one episode log (``.mcap``).

    ``official_decoder=True`` decodes every image with ``mcap_protobuf``'s DecoderFactory instead of the
    fast zero-copy parser (see :mod:`evaltool.logs.protobuf`; same results, for checks and benchmarks).
    """

    def __init__(self, path: str | Path, recover: bool = False, *, official_decoder: bool = False):
        from mcap.reader import SeekingReader

        self.path = Path(path)
        self.recover = recover
        self.stats = ReadStats()
        self.damage: str | None = None
        self._recovered: _Recovered | None = None
        self._small_cache: dict[str, list[tuple[int, dict]]] = {}
        self._image_decoders: ImageDecoders | None = None
        self.official_decoder = official_decoder
        if not self.path.is_file():
            raise LogError("no such episode log", path=self.path)
        self._file = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        try:
            self._mcap = SeekingReader(self._file, validate_crcs=True)
            self._summary = self._mcap.get_summary()
            if self._summary is None:
                raise LogError("the log has no summary section (not written by a finished writer)")
        except _damage_errors() + (LogError,) as exc:
            if not recover:
                self._file.close()
                raise LogError(
                    f"truncated or corrupt MCAP ({exc}); `evaltool inspect --recover` lists the messages before the damage",
                    path=self.path,
                ) from None
            self._recovered = self._scan_linear()
            self.damage = self._recovered.damage
            return
        found = self.verify() if recover else None
        if found is not None:  # a damaged chunk: read linearly, up to it
            self.read_linearly(found)

    def verify(self) -> str | None:
        """Read every chunk the summary indexes (decompress, check its CRC and records): the first
        damage found, as text, or ``None`` when every chunk reads."""
        from mcap.data_stream import ReadDataStream
        from mcap.opcode import Opcode
        from mcap.records import Chunk, Message
        from mcap.stream_reader import breakup_chunk

        if self._recovered is not None:
            return self.damage or None
        s = self._summary
        chunks = sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset)
        counts: dict[int, int] = {}
        for k, ci in enumerate(chunks):
            topics = sorted({s.channels[i].topic for i in ci.message_index_offsets if i in s.channels})
            where = (f"chunk {k + 1} of {len(chunks)} (bytes {ci.chunk_start_offset}-"
                     f"{ci.chunk_start_offset + ci.chunk_length}, {', '.join(topics) or 'no messages'})")
            try:
                self._file.seek(ci.chunk_start_offset)
                head = self._file.read(9)
                if len(head) < 9 or head[0] != Opcode.CHUNK:
                    raise ValueError("no chunk record at the offset the chunk index gives")
                chunk = Chunk.read(ReadDataStream(self._file))
                if len(chunk.data) != ci.compressed_size or chunk.uncompressed_size != ci.uncompressed_size:
                    raise ValueError("its sizes differ from the chunk index's")
                for record in breakup_chunk(chunk, validate_crc=True):
                    if isinstance(record, Message):
                        if record.channel_id not in s.channels:
                            raise ValueError(f"a message of unknown channel {record.channel_id}")
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            except _damage_errors() as exc:
                return f"{where} is damaged: {str(exc) or type(exc).__name__}"
        expected = s.statistics.channel_message_counts if s.statistics and chunks else {}  # unchunked: not counted
        for cid, n in expected.items():
            if counts.get(cid, 0) != n and cid in s.channels:
                return (f"{s.channels[cid].topic}: the summary counts {n} messages, the chunks hold "
                        f"{counts.get(cid, 0)}")
        return None

    def read_linearly(self, reason: str) -> None:
        """From now on, the messages read linearly up to the first damage (what ``recover`` keeps);
        ``reason``: what :meth:`verify` found, the damage when the linear read finds none."""
        self._recovered = self._scan_linear()
        self.damage = self._recovered.damage or reason
        self._small_cache.clear()

    # --- low level --------------------------------------------------------------------------------
    def _scan_linear(self) -> _Recovered:
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader

        rec = _Recovered()
        schemas: dict[int, Schema] = {}
        self._file.seek(0)
        last = "the start of the file"
        try:
            for record in StreamReader(self._file, skip_magic=False, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    schema = schemas.get(record.schema_id)
                    rec.topics[record.id] = (record.topic, schema.name if schema else "")
                    if schema is not None:
                        rec.schemas[record.topic] = schema
                elif isinstance(record, Message):
                    topic = rec.topics.get(record.channel_id, ("?", ""))[0]
                    rec.messages.append((topic, record.log_time, record.data))
                    last = f"{topic} at t={record.log_time} ns"
        except _damage_errors() as exc:
            rec.damage = f"damaged after {len(rec.messages)} messages (last good: {last}): {str(exc) or type(exc).__name__ + ' (the file ends early)'}"
        rec.messages.sort(key=lambda m: m[1])
        return rec

    def iter_raw(self, topics: Iterable[str]) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log_time ns, payload) of the given topics in log-time order."""
        wanted = list(topics)
        if self._recovered is not None:
            want = set(wanted)
            for m in self._recovered.messages:
                if m[0] in want:
                    yield m
            return
        last = "the first message"
        try:
            for _, channel, message in self._mcap.iter_messages(topics=wanted):
                last = f"{channel.topic} at t={message.log_time} ns"
                yield channel.topic, message.log_time, message.data
        except _damage_errors() as exc:
            raise LogError(f"corrupt chunk after {last} ({exc}); `evaltool inspect --recover` lists what reads", path=self.path) from None

    def topics(self) -> dict[str, tuple[str, int]]:
        """topic -> (schema name, message count)."""
        if self._recovered is not None:
            counts: dict[str, int] = {}
            for m in self._recovered.messages:
                counts[m[0]] = counts.get(m[0], 0) + 1
            return {t: (sch, counts.get(t, 0)) for t, sch in self._recovered.topics.values()}
        s = self._summary
        counts_by_id = s.statistics.channel_message_counts if s.statistics else {}
        return {
            ch.topic: (s.schemas[ch.schema_id].name if ch.schema_id in s.schemas else "", counts_by_id.get(cid, 0))
            for cid, ch in s.channels.items()
        }

    def time_range(self) -> tuple[int, int]:
        """(first, last) log time of any message, ns."""
        if self._recovered is not None:
            times = [m[1] for m in self._recovered.messages] or [0]
            return min(times), max(times)
        st = self._summary.statistics
        return (st.message_start_time, st.message_end_time) if st else (0, 0)

    def profile(self) -> str:
        """The MCAP header's profile (``evaltool.episode`` for our logs, ``ros2`` for ROS 2 recordings)."""
        return "" if self._recovered is not None else self._mcap.get_header().profile

    def chunk_plan(self, topics: Iterable[str]) -> ChunkPlan:
        """The chunks a read of ``topics`` decompresses, from the chunk index (what the mcap reader opens)."""
        if self._recovered is not None:
            raise LogError("a recovered log has no chunk index", path=self.path)
        want = set(topics)
        s = self._summary
        image_ids = {cid for cid, ch in s.channels.items() if not S.BY_TOPIC.get(ch.topic, S.DEPTH).small}
        chunks = comp = uncomp = img = 0
        for ci in s.chunk_indexes:
            ids = set(ci.message_index_offsets)
            if ids and not any(s.channels[i].topic in want for i in ids):
                continue
            chunks += 1
            comp += ci.compressed_size
            uncomp += ci.uncompressed_size
            img += bool(ids & image_ids)
        return ChunkPlan(chunks, comp, uncomp, img)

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

    def metadata(self) -> dict[str, str]:
        if self._recovered is not None:
            return {}
        for m in self._mcap.iter_metadata():
            if m.name == S.METADATA_NAME:
                return dict(m.metadata)
        return {}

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
        from evaltool.logs.truth import read_truth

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
    def _camera_poses(self) -> tuple[np.ndarray, np.ndarray]:
        rows = [(t, m) for t, m in self.messages(S.TF.topic) if m["child_frame_id"] == S.CAMERA_FRAME]
        times = np.array([t for t, _ in rows], dtype=np.int64)
        if not rows:
            return times, np.zeros((0, 4, 4))
        q = np.array([[m["rotation"][k] for k in "xyzw"] for _, m in rows], dtype=float)
        p = np.array([[m["translation"][k] for k in "xyz"] for _, m in rows], dtype=float)
        return times, make_T(quat_to_matrix(q), p)

    def observations(self, decode_rgb: bool = True, instances: bool = False) -> Iterator[Observation]:
        """Every logged frame as an Observation (depth float32 metres, read-only views where possible);
        ``instances``: privileged frames (:class:`~evaltool.data.observation.TruthFrame`) with the
        instance image of ``/truth/instances`` where logged (``None`` where not)."""
        if decode_rgb:
            import cv2

        self.load([S.TF.topic, S.DEPTH_CALIBRATION.topic, S.RGB_CALIBRATION.topic, S.STEP.topic])
        cam_t, cam_T = self._camera_poses()
        cal = [(t, _intrinsics(m)) for t, m in self.messages(S.DEPTH_CALIBRATION.topic)]
        rgb_cal = [(t, _intrinsics(m)) for t, m in self.messages(S.RGB_CALIBRATION.topic)]
        steps = self.messages(S.STEP.topic)
        step_t = np.array([t for t, _ in steps], dtype=np.int64)
        cal_t = np.array([t for t, _ in cal], dtype=np.int64)
        rgb_t = np.array([t for t, _ in rgb_cal], dtype=np.int64)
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
                from evaltool.logs.truth import decode_instances

                pending_ids = (t, decode_instances(decode(data, where)))
                self.stats.images_decoded += 1
                continue
            if topic == S.RGB.topic:
                img = decode(data, where)
                payload = img.data  # read once (the official decoder's messages copy on every access)
                bgr = cv2.imdecode(np.frombuffer(payload, np.uint8), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise LogError(f"{topic} at t={t} ns: undecodable {img.format} image", path=self.path)
                self.stats.images_decoded += 1
                self.stats.image_bytes += len(payload)
                pending_rgb = (t, bgr[..., ::-1])
                continue
            raw = decode(data, where)
            if not cal:
                self._require(S.DEPTH_CALIBRATION.topic)
            try:
                payload = raw.data
                depth = depth_from_raw(raw.encoding, raw.width, raw.height, raw.step, payload, where=where)
            except LogError as exc:
                raise LogError(exc.message, path=self.path) from None
            self.stats.images_decoded += 1
            self.stats.image_bytes += len(payload)
            k = int(np.searchsorted(cam_t, t, side="right")) - 1
            if k < 0:
                raise LogError(f"{where}no camera pose ({S.TF.topic} {S.WORLD_FRAME}->{S.CAMERA_FRAME}) at or before this frame", path=self.path)
            intr = cal[max(int(np.searchsorted(cal_t, t, side="right")) - 1, 0)][1]
            extras: dict[str, Any] = {"source": f"replay:{self.path.name}"}
            rgb = None
            if pending_rgb is not None and pending_rgb[0] == t:
                rgb = pending_rgb[1]
                if rgb_cal:
                    r_intr = rgb_cal[max(int(np.searchsorted(rgb_t, t, side="right")) - 1, 0)][1]
                    if r_intr != intr:
                        extras["rgb_intrinsics"] = r_intr
            pending_rgb = None
            ids = None
            if pending_ids is not None and pending_ids[0] == t:
                ids = pending_ids[1]
            pending_ids = None
            pos = heading = None
            j = int(np.searchsorted(step_t, t, side="right")) - 1
            if j >= 0:
                step = steps[j][1]
                pos = np.asarray(step["position"], dtype=float)
                heading = step.get("heading")
                extras["step_index"] = step["step_index"]
            obs = Observation(
                depth=depth,
                intrinsics=intr,
                T_world_camera=cam_T[k],
                timestamp_ns=int(t),
                rgb=rgb,
                agent_position=pos,
                agent_heading=heading,
                extras=extras,
            )
            yield TruthFrame.of(obs, ids) if instances else obs

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EpisodeLogReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
