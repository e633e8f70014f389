"""Protobuf wire format for the two Foxglove image schemas, written by hand (no protobuf dependency).

Images are the only large messages of an episode log. JSON would carry their bytes as base64 (about 18x
slower to read, see LIBRARY-NOTES), so ``foxglove.RawImage`` and ``foxglove.CompressedImage`` are written
with Foxglove's ``protobuf`` encoding: the schema record holds a serialized ``FileDescriptorSet`` of
Foxglove's own ``.proto`` files (field numbers as in foxglove-sdk ``schemas/proto/foxglove``), and each
message is the proto3 wire encoding. Decoding an image is a few varints and a zero-copy slice.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from evaltool.errors import LogError

# wire types
_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5

# FieldDescriptorProto.Type values
_T_INT64, _T_INT32, _T_FIXED32, _T_STRING, _T_MESSAGE, _T_BYTES = 3, 5, 7, 9, 11, 12

#: (name, number, type, type_name) of each field, as in foxglove-sdk's RawImage.proto / CompressedImage.proto
RAW_IMAGE_FIELDS = (
    ("timestamp", 1, _T_MESSAGE, ".google.protobuf.Timestamp"),
    ("frame_id", 7, _T_STRING, ""),
    ("width", 2, _T_FIXED32, ""),
    ("height", 3, _T_FIXED32, ""),
    ("encoding", 4, _T_STRING, ""),
    ("step", 5, _T_FIXED32, ""),
    ("data", 6, _T_BYTES, ""),
)
COMPRESSED_IMAGE_FIELDS = (
    ("timestamp", 1, _T_MESSAGE, ".google.protobuf.Timestamp"),
    ("frame_id", 4, _T_STRING, ""),
    ("data", 2, _T_BYTES, ""),
    ("format", 3, _T_STRING, ""),
)
_TIMESTAMP_FIELDS = (("seconds", 1, _T_INT64, ""), ("nanos", 2, _T_INT32, ""))


def _varint(value: int) -> bytes:
    if value < 0:
        value += 1 << 64
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _tag(number: int, wire: int) -> bytes:
    return _varint((number << 3) | wire)


def _len_field(number: int, payload: bytes) -> bytes:
    return _tag(number, _LEN) + _varint(len(payload)) + payload


def _str_field(number: int, text: str) -> bytes:
    return _len_field(number, text.encode("utf-8"))


def _int_field(number: int, value: int) -> bytes:
    return _tag(number, _VARINT) + _varint(int(value))


# --- descriptors (the schema record's data) -----------------------------------------------------------


def _field_descriptor(name: str, number: int, ftype: int, type_name: str) -> bytes:
    out = _str_field(1, name) + _int_field(3, number) + _int_field(4, 1) + _int_field(5, ftype)
    if type_name:
        out += _str_field(6, type_name)
    parts = name.split("_")
    json_name = parts[0] + "".join(p[:1].upper() + p[1:] for p in parts[1:])
    return out + _str_field(10, json_name)


def _file_descriptor(name: str, package: str, deps: tuple[str, ...], message: str, fields) -> bytes:
    msg = _str_field(1, message) + b"".join(_len_field(2, _field_descriptor(*f)) for f in fields)
    out = _str_field(1, name) + _str_field(2, package)
    out += b"".join(_str_field(3, d) for d in deps)
    return out + _len_field(4, msg) + _str_field(12, "proto3")


def file_descriptor_set(message: str) -> bytes:
    """Serialized ``google.protobuf.FileDescriptorSet`` for ``foxglove.RawImage`` or ``foxglove.CompressedImage``."""
    fields = {"RawImage": RAW_IMAGE_FIELDS, "CompressedImage": COMPRESSED_IMAGE_FIELDS}[message]
    ts = _file_descriptor("google/protobuf/timestamp.proto", "google.protobuf", (), "Timestamp", _TIMESTAMP_FIELDS)
    img = _file_descriptor(f"foxglove/{message}.proto", "foxglove", ("google/protobuf/timestamp.proto",), message, fields)
    return _len_field(1, ts) + _len_field(1, img)


# --- messages -----------------------------------------------------------------------------------------


def _timestamp(t_ns: int) -> bytes:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return _len_field(1, _int_field(1, sec) + _int_field(2, nsec))


def encode_raw_image(t_ns: int, frame_id: str, width: int, height: int, encoding: str, step: int, data) -> bytes:
    """proto3 bytes of a ``foxglove.RawImage``; ``data`` is any buffer (bytes, contiguous array)."""
    mv = memoryview(data).cast("B")
    head = b"".join(
        (
            _timestamp(t_ns),
            _tag(2, _I32) + struct.pack("<I", width),
            _tag(3, _I32) + struct.pack("<I", height),
            _str_field(4, encoding),
            _tag(5, _I32) + struct.pack("<I", step),
            _str_field(7, frame_id),
            _tag(6, _LEN) + _varint(mv.nbytes),
        )
    )
    return head + mv.tobytes()


def encode_compressed_image(t_ns: int, frame_id: str, fmt: str, data: bytes) -> bytes:
    """proto3 bytes of a ``foxglove.CompressedImage`` (``fmt``: ``jpeg`` or ``png``)."""
    return b"".join((_timestamp(t_ns), _str_field(3, fmt), _str_field(4, frame_id), _len_field(2, bytes(data))))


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
    """Top-level fields of a proto3 message: number -> int (varint / fixed) or memoryview (length-delimited)."""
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
    except (IndexError, struct.error, ValueError) as exc:
        raise LogError(f"malformed protobuf message: {exc}") from None
    return out


def _decode_timestamp(value) -> int:
    if value is None:
        return 0
    f = parse_fields(value)
    return int(f.get(1, 0)) * 1_000_000_000 + int(f.get(2, 0))


def _text(value) -> str:
    return "" if value is None else bytes(value).decode("utf-8")


@dataclass(frozen=True)
class RawImageMsg:
    """A decoded ``foxglove.RawImage``; ``data`` is a zero-copy view into the message bytes."""

    timestamp_ns: int
    frame_id: str
    width: int
    height: int
    encoding: str
    step: int
    data: memoryview


@dataclass(frozen=True)
class CompressedImageMsg:
    timestamp_ns: int
    frame_id: str
    format: str
    data: memoryview


def decode_raw_image(data) -> RawImageMsg:
    f = parse_fields(data)
    return RawImageMsg(
        timestamp_ns=_decode_timestamp(f.get(1)),
        frame_id=_text(f.get(7)),
        width=int(f.get(2, 0)),
        height=int(f.get(3, 0)),
        encoding=_text(f.get(4)),
        step=int(f.get(5, 0)),
        data=f.get(6, memoryview(b"")),
    )


def decode_compressed_image(data) -> CompressedImageMsg:
    f = parse_fields(data)
    return CompressedImageMsg(
        timestamp_ns=_decode_timestamp(f.get(1)),
        frame_id=_text(f.get(4)),
        format=_text(f.get(3)),
        data=f.get(2, memoryview(b"")),
    )
