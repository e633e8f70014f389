"""Reading an episode log's MCAP file with its damage found: every chunk read is checked against its
CRC, :meth:`ChunkedLogReader.verify` reads them all, and ``recover=True`` reads a truncated or damaged
file linearly, keeping every message before the damage. :class:`~evaltool.logs.reader.EpisodeLogReader`
decodes the records on top of it."""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from evaltool.errors import LogError
from evaltool.logs import schemas as S


def _damage_errors() -> tuple[type[BaseException], ...]:
    from mcap.exceptions import McapError

    errs: list[type[BaseException]] = [McapError, struct.error, EOFError, ValueError, RuntimeError, OSError]
    try:
        import zstandard

        errs.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap pulls zstandard in
        pass
    return tuple(errs)


@dataclass(frozen=True)
class ChunkPlan:
    """The chunks a query on some topics must decompress (from the chunk index)."""

    chunks: int
    compressed_bytes: int
    uncompressed_bytes: int
    image_chunks: int


@dataclass
class _Recovered:
    """Messages of a damaged log read linearly up to the damage."""

    topics: dict[int, tuple[str, str]] = field(default_factory=dict)  # channel id -> (topic, schema name)
    schemas: dict[str, Any] = field(default_factory=dict)  # topic -> its mcap Schema record
    messages: list[tuple[str, int, bytes]] = field(default_factory=list)
    damage: str = ""


class ChunkedLogReader:
    """The messages of one MCAP file, raw (topic, log time, payload), from its chunk index or, once
    damage was found with ``recover``, from a linear read up to the damage."""

    def __init__(self, path: str | Path, recover: bool = False):
        from mcap.reader import SeekingReader  # the logs extra

        self.path = Path(path)
        self.recover = recover
        self.damage: str | None = None
        self._recovered: _Recovered | None = None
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

    def metadata(self) -> dict[str, str]:
        if self._recovered is not None:
            return {}
        for m in self._mcap.iter_metadata():
            if m.name == S.METADATA_NAME:
                return dict(m.metadata)
        return {}

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ChunkedLogReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
