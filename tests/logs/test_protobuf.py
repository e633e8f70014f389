import numpy as np
import pytest

from evaltool.errors import LogError
from evaltool.logs import protobuf as P


def test_raw_image_round_trip():
    data = np.arange(12, dtype="<u2").tobytes()
    msg = P.decode_raw_image(P.encode_raw_image(3_000_000_007, "camera", 3, 2, "16UC1", 6, data))
    assert (msg.timestamp_ns, msg.frame_id, msg.width, msg.height, msg.encoding, msg.step) == (3_000_000_007, "camera", 3, 2, "16UC1", 6)
    assert bytes(msg.data) == data


def test_compressed_image_round_trip():
    msg = P.decode_compressed_image(P.encode_compressed_image(5, "rgb", "png", b"\x89PNG..."))
    assert (msg.timestamp_ns, msg.frame_id, msg.format, bytes(msg.data)) == (5, "rgb", "png", b"\x89PNG...")


def test_truncated_message_is_a_log_error():
    b = P.encode_raw_image(1, "c", 2, 2, "32FC1", 8, bytes(16))
    with pytest.raises(LogError, match="malformed protobuf"):
        P.decode_raw_image(b[:-5])


def test_descriptor_matches_foxglove_proto_when_protobuf_is_installed():
    """The hand-built FileDescriptorSet parses with the real protobuf library and decodes our bytes."""
    pb = pytest.importorskip("google.protobuf.descriptor_pb2")
    from google.protobuf import descriptor_pool, message_factory

    fds = pb.FileDescriptorSet.FromString(P.file_descriptor_set("RawImage"))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.RawImage"))
    m = cls.FromString(P.encode_raw_image(1_500_000_000, "cam", 4, 1, "mono8", 4, b"abcd"))
    assert (m.timestamp.seconds, m.timestamp.nanos, m.width, m.encoding, m.data) == (1, 500_000_000, 4, "mono8", b"abcd")
