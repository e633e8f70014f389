"""The chunk layout of an episode log (``.mcap``) and its crash safety: image messages (depth, RGB, BEV,
the path) go into image chunks; all small messages are buffered and written in chunks of their own
(``small_batch_bytes``), so the chunk index lets a trajectory pass skip every image chunk without
decompressing it; :meth:`ChunkedLogWriter.checkpoint` writes everything pending and hands it to the
operating system. :class:`~evaltool.logs.writer.EpisodeLogWriter` writes the records through it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from evaltool.errors import LogError
from evaltool.logs import schemas as S
from evaltool.logs.protobuf import register_schema


class ChunkedLogWriter:
    """An MCAP file of evaltool's profile with its metadata record, written in image and small chunks."""

    def __init__(self, path: str | Path, *, compression: str, chunk_size_bytes: int, small_batch_bytes: int,
                 metadata: dict[str, Any]):
        from mcap.writer import CompressionType, Writer  # the logs extra

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._small_batch_bytes = small_batch_bytes
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._mcap = Writer(self._file, chunk_size=chunk_size_bytes, compression=comp)
        self._mcap.start(profile=S.LOG_PROFILE, library="evaltool")
        self._channel_ids: dict[str, int] = {}
        self._small: list[tuple[int, int, bytes]] = []
        self._small_bytes = 0
        self._closed = False
        self.counts: dict[str, int] = {}
        self._mcap.add_metadata(S.METADATA_NAME, {str(k): str(v) for k, v in metadata.items()})

    # --- plumbing ---------------------------------------------------------------------------------
    def _channel(self, ch: S.Channel) -> int:
        cid = self._channel_ids.get(ch.topic)
        if cid is None:
            if ch.encoding == "protobuf":  # the official Foxglove FileDescriptorSet (mcap_protobuf)
                sid = register_schema(self._mcap, ch.schema)
            else:
                sid = self._mcap.register_schema(name=ch.schema, encoding=ch.schema_encoding, data=S.schema_bytes(ch))
            cid = self._mcap.register_channel(topic=ch.topic, message_encoding=ch.encoding, schema_id=sid)
            self._channel_ids[ch.topic] = cid
        return cid

    def _check_open(self):
        if self._closed:
            raise LogError("log is closed", path=self.path)

    def _write_small(self, ch: S.Channel, t_ns: int, msg: dict[str, Any]) -> None:
        self._check_open()
        data = json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
        self._small.append((self._channel(ch), int(t_ns), data))
        self._small_bytes += len(data)
        self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1
        if self._small_bytes >= self._small_batch_bytes:
            self.flush_small()

    def _write_image(self, ch: S.Channel, t_ns: int, data: bytes) -> None:
        self._check_open()
        cid = self._channel(ch)
        # the pending chunk must hold images only: small messages wait in their buffer
        self._mcap.add_message(cid, log_time=int(t_ns), publish_time=int(t_ns), data=data)
        self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1

    def flush_small(self) -> None:
        """Close the pending image chunk and write the buffered small messages as chunk(s) of their own."""
        if not self._small:
            return
        self._mcap.flush()
        for cid, t, data in self._small:
            self._mcap.add_message(cid, log_time=t, publish_time=t, data=data)
        self._mcap.flush()
        self._small.clear()
        self._small_bytes = 0

    def checkpoint(self) -> None:
        """Write every pending message (small ones, the open image chunk) and flush the file to the
        operating system: what a killed process leaves is readable with ``--recover`` up to here."""
        self._check_open()
        self.flush_small()
        self._mcap.flush()
        self._file.flush()

    # --- lifetime ---------------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self.flush_small()
        self._mcap.finish()
        self._file.close()
        self._closed = True

    def __enter__(self) -> ChunkedLogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if isinstance(exc, OSError) and exc.filename is None:  # a write that failed (a full disk) names the log
            exc.filename = str(self.path)
        try:
            self.close()
        except OSError as err:
            if err.filename is None:
                err.filename = str(self.path)
            raise
