"""Foxglove image messages through the official packages (``foxglove-schemas-protobuf``, ``mcap-protobuf-support``).

Images are the bulk of an episode log. JSON would carry their bytes as base64 (about 18x
slower to read, measured with the mcap readers), so ``foxglove.RawImage`` and ``foxglove.CompressedImage`` use
Foxglove's ``protobuf`` encoding.

Writing is the official path: the messages are the generated classes of ``foxglove-schemas-protobuf`` and
the schema record is the ``FileDescriptorSet`` that ``mcap_protobuf.schema.register_schema`` builds from
them, so a schema change upstream reaches our logs with the package. (``mcap_protobuf.writer.Writer``
itself is not used: it owns its MCAP writer and cannot flush a chunk, and the episode writer must close
image chunks before it writes small messages, see :mod:`evaltool.logs.writer`.)

Reading has two decoders. ``mcap_protobuf.decoder.DecoderFactory`` builds classes from each log's own
schema record and reads any protobuf image; it copies the pixel bytes twice (into protobuf's arena, then
into a new ``bytes`` on every ``.data`` access), which cost 5-8% of the depth read rate on noisy zstd
depth (more where decompression is cheap) and took the reader below its goal (0.8 of a bare mcap
iteration on noisy zstd depth; ``make bench``, docs/episode-log.md). So where a
log's schema record describes the message with exactly the field numbers and types of the official
class, a small proto3 wire parser reads the top-level fields instead and hands out the pixels as a
zero-copy view; any other schema (an older or newer upstream layout) goes to the official factory.
Logs written by the earlier hand-written encoder have the same layout and take the fast path.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from evaltool.errors import LogError

#: schema name -> (module of foxglove_schemas_protobuf, class name)
_CLASSES = {
    "foxglove.RawImage": ("foxglove_schemas_protobuf.RawImage_pb2", "RawImage"),
    "foxglove.CompressedImage": ("foxglove_schemas_protobuf.CompressedImage_pb2", "CompressedImage"),
}


def message_class(schema_name: str) -> type:
    """The official generated class of ``foxglove.RawImage`` or ``foxglove.CompressedImage``."""
    import importlib

    module, cls = _CLASSES[schema_name]
    return getattr(importlib.import_module(module), cls)


def register_schema(mcap_writer, schema_name: str) -> int:
    """Register the official schema (a serialized ``FileDescriptorSet``) on an ``mcap`` writer; its id."""
    from mcap_protobuf.schema import register_schema as _register

    return _register(mcap_writer, message_class(schema_name))


def encode_raw_image(t_ns: int, frame_id: str, width: int, height: int, encoding: str, step: int, data) -> bytes:
    """Serialized ``foxglove.RawImage``; ``data`` is any buffer (bytes, contiguous array)."""
    msg = message_class("foxglove.RawImage")(
        frame_id=frame_id, width=int(width), height=int(height), encoding=encoding, step=int(step),
        data=memoryview(data).cast("B").tobytes(),
    )  # fmt: skip
    msg.timestamp.FromNanoseconds(int(t_ns))
    return msg.SerializeToString()


def encode_compressed_image(t_ns: int, frame_id: str, fmt: str, data: bytes) -> bytes:
    """Serialized ``foxglove.CompressedImage`` (``fmt``: ``jpeg`` or ``png``)."""
    msg = message_class("foxglove.CompressedImage")(frame_id=frame_id, format=fmt, data=bytes(data))
    msg.timestamp.FromNanoseconds(int(t_ns))
    return msg.SerializeToString()


def timestamp_ns(msg: Any) -> int:
    """A decoded message's ``timestamp`` in integer nanoseconds."""
    return int(msg.timestamp.seconds) * 1_000_000_000 + int(msg.timestamp.nanos)


@dataclass(frozen=True)
class RawImageMsg:
    """A decoded ``foxglove.RawImage``; ``data`` is a zero-copy view (fast path) or ``bytes``."""

    timestamp_ns: int
    frame_id: str
    width: int
    height: int
    encoding: str
    step: int
    data: memoryview | bytes


@dataclass(frozen=True)
class CompressedImageMsg:
    """A decoded ``foxglove.CompressedImage``; ``data`` as in :class:`RawImageMsg`."""

    timestamp_ns: int
    frame_id: str
    format: str
    data: memoryview | bytes


_RESULT = {"foxglove.RawImage": RawImageMsg, "foxglove.CompressedImage": CompressedImageMsg}


def official_layout(schema_name: str) -> dict[str, tuple[int, int]]:
    """field name -> (number, FieldDescriptor type) of the official class."""
    return {f.name: (f.number, f.type) for f in message_class(schema_name).DESCRIPTOR.fields}


def schema_layout(schema) -> dict[str, tuple[int, int]] | None:
    """field name -> (number, type) of ``schema.name`` in an MCAP schema record's FileDescriptorSet (None: absent)."""
    from google.protobuf.descriptor_pb2 import FileDescriptorSet
    from google.protobuf.message import DecodeError

    try:
        fds = FileDescriptorSet.FromString(schema.data)
    except DecodeError:
        return None
    for fd in fds.file:
        for m in fd.message_type:
            full_name = f"{fd.package}.{m.name}" if fd.package else m.name
            if full_name == schema.name:
                return {f.name: (f.number, f.type) for f in m.field}
    return None


# --- the fast decoder: top-level fields of a proto3 message -------------------------------------------

_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5  # wire types


def _read_varint(buf: memoryview, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7


def parse_fields(data) -> dict[int, object]:
    """Top-level fields of a proto3 message: number -> int (varint / fixed) or memoryview (length-delimited).

    Raises ``ValueError`` on bytes that are not a protobuf message.
    """
    buf = memoryview(data).cast("B")
    out: dict[int, object] = {}
    pos, end = 0, len(buf)
    try:
        while pos < end:
            key, pos = _read_varint(buf, pos)
            number, wire = key >> 3, key & 7
            if wire == _VARINT:
                out[number], pos = _read_varint(buf, pos)
            elif wire == _LEN:
                n, pos = _read_varint(buf, pos)
                if pos + n > end:
                    raise ValueError("length past the end of the message")
                out[number] = buf[pos : pos + n]
                pos += n
            elif wire == _I32:
                out[number] = struct.unpack_from("<I", buf, pos)[0]
                pos += 4
            elif wire == _I64:
                out[number] = struct.unpack_from("<Q", buf, pos)[0]
                pos += 8
            else:
                raise ValueError(f"unsupported wire type {wire}")
    except (IndexError, struct.error) as exc:
        raise ValueError(f"truncated message ({exc})") from None
    return out


def _fast_decoder(schema_name: str, layout: dict[str, tuple[int, int]]) -> Callable[[bytes], Any]:
    numbers = {name: num for name, (num, _) in layout.items()}
    result = _RESULT[schema_name]
    text_fields = ("frame_id", "encoding", "format")

    def decode(data: bytes):
        f = parse_fields(data)
        values: dict[str, Any] = {}
        for name in result.__dataclass_fields__:
            if name == "timestamp_ns":
                ts = f.get(numbers["timestamp"])
                tf = parse_fields(ts) if ts is not None else {}
                values[name] = int(tf.get(1, 0)) * 1_000_000_000 + int(tf.get(2, 0))
            elif name in text_fields:
                v = f.get(numbers[name])
                values[name] = "" if v is None else bytes(v).decode("utf-8")
            elif name == "data":
                values[name] = f.get(numbers[name], memoryview(b""))
            else:
                values[name] = int(f.get(numbers[name], 0))
        return result(**values)

    return decode


def _from_official(schema_name: str, fn: Callable[[bytes], Any]) -> Callable[[bytes], Any]:
    result = _RESULT[schema_name]

    def decode(data: bytes):
        m = fn(data)
        values = {n: getattr(m, n) for n in result.__dataclass_fields__ if n != "timestamp_ns"}
        return result(timestamp_ns=timestamp_ns(m), **values)

    return decode


class ImageDecoders:
    """Decoders of image channels, one per schema record: ``decoder(schema)(data, where)``.

    The fast wire parser where the record has the official layout (module docstring), else (or with
    ``official=True``) ``mcap_protobuf``'s ``DecoderFactory``. Both return :class:`RawImageMsg` /
    :class:`CompressedImageMsg`; a malformed message is one :class:`LogError` naming ``where``.
    """

    def __init__(self, official: bool = False) -> None:
        from mcap_protobuf.decoder import DecoderFactory

        self.official = official
        self._factory = DecoderFactory()
        self._cache: dict[int, Callable[[bytes, str], Any]] = {}
        #: schema id -> "fast" or "official": which decoder each schema record got
        self.kinds: dict[int, str] = {}

    def decoder(self, schema, path=None) -> Callable[[bytes, str], Any]:
        """The decoder of messages of ``schema`` (an MCAP Schema record); ``decode(data, where)``."""
        decode = self._cache.get(schema.id)
        if decode is not None:
            return decode
        from google.protobuf.message import DecodeError
        from mcap.exceptions import McapError

        if schema.name not in _RESULT:
            raise LogError(f"unexpected image schema {schema.name!r} (expected {' or '.join(_RESULT)})", path=path)
        if schema.encoding != "protobuf":
            raise LogError(f"schema {schema.name!r} is not a protobuf schema (encoding {schema.encoding!r})", path=path)
        layout = None if self.official else schema_layout(schema)
        if layout is not None and layout == official_layout(schema.name):
            fn, kind, errors = _fast_decoder(schema.name, layout), "fast", (ValueError,)
        else:
            try:
                official = self._factory.decoder_for("protobuf", schema)
            except (McapError, DecodeError, TypeError, ValueError) as exc:
                raise LogError(f"unreadable protobuf schema {schema.name!r} ({exc})", path=path) from None
            fn, kind, errors = _from_official(schema.name, official), "official", (DecodeError,)

        def decode(data: bytes, where: str) -> Any:
            try:
                return fn(data)
            except errors as exc:
                raise LogError(f"{where}malformed protobuf message ({exc})", path=path) from None

        self._cache[schema.id] = decode
        self.kinds[schema.id] = kind
        return decode
