"""Logs written by the earlier hand-written protobuf encoder (tests/logs/data/README.md) still read."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader

from .conftest import make_observation

DATA = Path(__file__).with_name("data")


@pytest.mark.parametrize("official", [False, True], ids=["fast-decoder", "official-decoder"])
@pytest.mark.parametrize("name,frames,enc", [("legacy_handwritten_16uc1.mcap", 3, "16UC1"), ("legacy_handwritten_32fc1.mcap", 2, "32FC1")])
def test_legacy_log_reads_back(name, frames, enc, official):
    with EpisodeLogReader(DATA / name, official_decoder=official) as r:
        assert r.metadata()["depth_encoding"] == enc
        assert r.episode().episode_id == "42"
        tr = r.trajectory()
        np.testing.assert_allclose(tr.positions[:, 2], [2.0 - 0.25 * i for i in range(frames)])
        assert [d["cache_key"] for d in r.decisions()] == [f"k{i}" for i in range(frames)]
        obs = list(r.observations())
        assert set(r._image_decoders.kinds.values()) == {"official" if official else "fast"}
    assert len(obs) == frames
    for i, o in enumerate(obs):
        ref = make_observation(i)
        assert o.timestamp_ns == i * 100_000_000 and o.depth.shape == (24, 32)
        if enc == "16UC1":
            assert np.abs(o.depth - ref.depth).max() <= 0.0005 + 1e-6
            np.testing.assert_array_equal(o.rgb, ref.rgb)  # PNG
        else:
            np.testing.assert_array_equal(o.depth, ref.depth)
            assert np.abs(o.rgb.astype(int) - ref.rgb).mean() < 4  # JPEG q90
        np.testing.assert_allclose(o.T_world_camera, ref.T_world_camera, atol=1e-12)


def test_legacy_log_reads_with_the_official_decoder_factory():
    with open(DATA / "legacy_handwritten_16uc1.mcap", "rb") as f:
        msgs = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=[S.DEPTH.topic, S.BEV.topic]))
    depth = [d for _, c, _, d in msgs if c.topic == S.DEPTH.topic]
    assert [(d.width, d.height, d.encoding, d.step) for d in depth] == [(32, 24, "16UC1", 64)] * 3
    (bev,) = [d for _, c, _, d in msgs if c.topic == S.BEV.topic]
    img = cv2.imdecode(np.frombuffer(bev.data, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
    assert bev.format == "png" and img.shape == (16, 16, 3)
    assert (img[4:8, 2:12] == (10, 200, 30)).all() and img.sum() == 40 * 240
