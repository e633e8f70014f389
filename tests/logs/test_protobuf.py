"""Images through the official Foxglove classes: encoding, the schema record, the official decoder factory."""

import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from evaltool.errors import LogError
from evaltool.logs import protobuf as P
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader

from .conftest import make_observation
from .test_log_roundtrip import write_log


def test_raw_image_bytes_are_the_official_message():
    data = np.arange(6, dtype="<u2").reshape(2, 3)
    m = RawImage.FromString(P.encode_raw_image(3_000_000_007, "camera", 3, 2, "16UC1", 6, data))
    assert (m.timestamp.seconds, m.timestamp.nanos, m.frame_id) == (3, 7, "camera")
    assert (m.width, m.height, m.encoding, m.step) == (3, 2, "16UC1", 6)
    assert m.data == data.tobytes() and P.timestamp_ns(m) == 3_000_000_007


def test_compressed_image_bytes_are_the_official_message():
    m = CompressedImage.FromString(P.encode_compressed_image(5, "rgb", "png", b"\x89PNG..."))
    assert (P.timestamp_ns(m), m.frame_id, m.format, m.data) == (5, "rgb", "png", b"\x89PNG...")


def test_log_schema_records_are_the_official_descriptor_sets(tmp_path, episode):
    p = write_log(tmp_path / "ep.mcap", episode, n=1)
    with open(p, "rb") as f:
        schemas = {s.name: s for s in make_reader(f).get_summary().schemas.values()}
    for name, cls in (("foxglove.RawImage", RawImage), ("foxglove.CompressedImage", CompressedImage)):
        assert schemas[name].encoding == "protobuf"
        assert schemas[name].data == build_file_descriptor_set(cls).SerializeToString()
        assert S.schema_bytes(S.DEPTH if name.endswith("RawImage") else S.BEV) == schemas[name].data


def test_official_decoder_factory_reads_a_log(tmp_path, episode):
    """What a third-party tool sees: mcap + mcap_protobuf's DecoderFactory, no evaltool code."""
    p = write_log(tmp_path / "ep.mcap", episode, n=3)
    with open(p, "rb") as f:
        got = {}
        for _, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=[S.DEPTH.topic, S.RGB.topic, S.BEV.topic]
        ):
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert [len(got[t]) for t in (S.DEPTH.topic, S.RGB.topic, S.BEV.topic)] == [3, 3, 1]
    for i, (t, d) in enumerate(got[S.DEPTH.topic]):
        assert type(d).DESCRIPTOR.full_name == "foxglove.RawImage" and P.timestamp_ns(d) == t == i * 100_000_000
        assert (d.width, d.height, d.encoding, d.step, d.frame_id) == (32, 24, "16UC1", 64, "camera")
        mm = np.frombuffer(d.data, "<u2").reshape(24, 32)
        assert np.abs(mm / 1000.0 - make_observation(i).depth).max() <= 0.0005 + 1e-6
    assert {(d.format, d.frame_id) for _, d in got[S.RGB.topic]} == {("png", "camera_rgb")}
    assert got[S.BEV.topic][0][1].data.startswith(b"\x89PNG")


def test_malformed_image_message_is_one_line(tmp_path, episode):
    from evaltool.logs.writer import EpisodeLogWriter

    good = P.encode_raw_image(7, "camera", 2, 2, "32FC1", 8, bytes(16))
    with EpisodeLogWriter(tmp_path / "e.mcap") as w:
        w.write_episode(episode)
        w.write_observation(make_observation(0), 0)
        w._write_image(S.DEPTH, 7, good[:-5])
    with EpisodeLogReader(tmp_path / "e.mcap") as r, pytest.raises(LogError, match=r"e\.mcap.*/camera/depth at t=7 ns: malformed protobuf message"):
        list(r.observations())


@pytest.mark.parametrize("enc", ["16UC1", "32FC1"])
def test_fast_and_official_decoders_read_the_same(tmp_path, episode, enc):
    from evaltool.logs.writer import LogConfig

    p = write_log(tmp_path / "ep.mcap", episode, n=3, config=LogConfig(rgb_format="jpeg", depth_encoding=enc))
    got = {}
    for official in (False, True):
        with EpisodeLogReader(p, official_decoder=official) as r:
            got[official] = list(r.observations())
            assert set(r._image_decoders.kinds.values()) == {"official" if official else "fast"}
            assert r.stats.images_decoded == 6
    for a, b in zip(got[False], got[True], strict=True):
        np.testing.assert_array_equal(a.depth, b.depth)
        np.testing.assert_array_equal(a.rgb, b.rgb)
        assert a.timestamp_ns == b.timestamp_ns


def _schema_with_width_number(number: int):
    from google.protobuf import descriptor_pool, message_factory
    from mcap.records import Schema

    fds = build_file_descriptor_set(RawImage)
    (width,) = [f for f in fds.file[-1].message_type[0].field if f.name == "width"]
    width.number = number
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.RawImage"))
    return Schema(id=9, name="foxglove.RawImage", encoding="protobuf", data=fds.SerializeToString()), cls


def test_other_schema_layout_goes_to_the_official_decoder():
    """A log whose RawImage has other field numbers (another upstream version) is not read by field number."""
    schema, cls = _schema_with_width_number(9)
    data = cls(width=5, height=2, encoding="mono8", step=5, data=b"0123456789").SerializeToString()
    dec = P.ImageDecoders()
    msg = dec.decoder(schema)(data, "")
    assert dec.kinds[9] == "official"
    assert (msg.width, msg.height, msg.encoding, bytes(msg.data)) == (5, 2, "mono8", b"0123456789")
    assert P.schema_layout(schema) != P.official_layout("foxglove.RawImage")


def test_fast_decoder_refuses_garbage_and_other_schemas():
    from mcap.records import Schema

    ok = Schema(id=1, name="foxglove.RawImage", encoding="protobuf", data=build_file_descriptor_set(RawImage).SerializeToString())
    dec = P.ImageDecoders()
    with pytest.raises(LogError, match=r"x: malformed protobuf message"):
        dec.decoder(ok)(b"\x0a\xff\xff", "x: ")
    assert dec.kinds[1] == "fast"
    with pytest.raises(LogError, match="unexpected image schema 'foxglove.Grid'"):
        dec.decoder(Schema(id=2, name="foxglove.Grid", encoding="protobuf", data=b""))
    with pytest.raises(LogError, match="unreadable protobuf schema"):
        dec.decoder(Schema(id=3, name="foxglove.RawImage", encoding="protobuf", data=b"\xff\xff"))
