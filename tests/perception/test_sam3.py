"""The SAM 3 adapter's torch plumbing, with a small torch module in place of SAM 3."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from evaltool.data.observation import CameraIntrinsics, Observation  # noqa: E402
from evaltool.errors import ConfigError, PerceptionError  # noqa: E402
from evaltool.perception.segmenters import make_segmenter  # noqa: E402
from evaltool.perception.segmenters.sam3 import Sam3Segmenter, choose_device  # noqa: E402

RGB = CameraIntrinsics.from_hfov(90.0, 224, 224)
DEPTH = CameraIntrinsics.from_hfov(90.0, 256, 256)


class TinyPromptNet(torch.nn.Module):
    """Per prompt one instance: ``left`` lights up where the image is red, ``right`` where it is blue;
    other prompts score 0. A 1x1 convolution, so pre-processing (normalisation) matters."""

    def __init__(self):
        super().__init__()
        self.conv = torch.nn.Conv2d(3, 2, 1)
        with torch.no_grad():
            self.conv.weight.zero_()
            self.conv.bias.fill_(-5.0)
            self.conv.weight[0, 0] = 10.0  # red channel (normalised to [-1, 1]) -> logit
            self.conv.weight[1, 2] = 10.0
        self.calls: list[int] = []

    def forward(self, images, prompts):
        self.calls.append(len(prompts))
        maps = self.conv(images)[:, :, ::4, ::4]  # a coarser output, as real models give
        idx = {"left": 0, "right": 1}
        logits = torch.stack([maps[b, idx.get(p, 0)] for b, p in enumerate(prompts)])[:, None]
        scores = torch.tensor([[0.9 if p in idx else 0.0] for p in prompts])
        return logits, scores


def _obs():
    rgb = np.zeros((224, 224, 3), np.uint8)
    rgb[:, :112, 0] = 255  # left half red
    rgb[:, 112:, 2] = 255  # right half blue
    return Observation(np.full((256, 256), 2.0, np.float32), DEPTH, np.eye(4), rgb=rgb, extras={"rgb_intrinsics": RGB})


def test_prompts_batched_and_masks_resampled_to_depth():
    net = TinyPromptNet()
    seg = Sam3Segmenter(Sam3Segmenter.Config(image_size=64, batch_size=2, device="cpu"), model=net)
    out = seg.segment(_obs(), ("left", "right", "sofa"))
    assert net.calls == [2, 1]  # three prompts, two at a time
    assert [s.label for s in out] == ["left", "right"]  # 'sofa' scored 0: dropped
    left, right = out[0].mask, out[1].mask
    assert left.shape == (256, 256) and not (left & right).any()
    cols = np.flatnonzero(left.any(axis=0))
    assert cols[0] == 0 and abs(int(cols[-1]) - 127) <= 8  # the left half at depth pixels (model cells: 16 px)
    assert out[0].score == pytest.approx(0.9) and seg.input_image(_obs()).shape == (224, 224, 3)


def test_preprocess_normalises_and_resizes():
    seg = Sam3Segmenter(Sam3Segmenter.Config(image_size=32, device="cpu"), model=TinyPromptNet())
    x = seg.preprocess(_obs().rgb)
    assert tuple(x.shape) == (1, 3, 32, 32) and x.dtype == torch.float32
    assert float(x[0, 0, 0, 0]) == pytest.approx(1.0) and float(x[0, 2, 0, 0]) == pytest.approx(-1.0)
    with pytest.raises(PerceptionError, match=r"expected an RGB image \(H, W, 3\)"):
        seg.preprocess(np.zeros((4, 4)))


def test_device_choice_and_bad_inputs():
    assert choose_device("cpu") == "cpu"
    assert choose_device("auto") == ("cuda" if torch.cuda.is_available() else "cpu")
    if not torch.cuda.is_available():
        with pytest.raises(PerceptionError, match="torch sees no CUDA device"):
            choose_device("cuda")
    with pytest.raises(ConfigError, match="device = 'tpu'"):
        make_segmenter("sam3", {"device": "tpu"})
    seg = make_segmenter("sam3", {"device": "cpu", "checkpoint": "/nonexistent/sam3.pt"})
    with pytest.raises(PerceptionError, match="needs segmenter_config.checkpoint, a local checkpoint file"):
        seg.segment(_obs(), ("sofa",))
    no_rgb = Observation(np.ones((256, 256), np.float32), DEPTH, np.eye(4))
    with pytest.raises(PerceptionError, match="needs the RGB image"):
        Sam3Segmenter(Sam3Segmenter.Config(device="cpu"), model=TinyPromptNet()).segment(no_rgb, ("left",))


class StatefulProcessor:
    """The ``sam3`` package's processor protocol as it behaves: ``set_image`` runs the image encoder and
    returns a state; ``set_text_prompt`` writes its results into that state and returns it."""

    def __init__(self):
        self.encoded = 0
        self.decoded: list[str] = []

    def set_image(self, image):
        self.encoded += 1
        return {"size": image.size}

    def set_text_prompt(self, state, prompt):
        self.decoded.append(prompt)
        w, h = state["size"]
        n = 1 if prompt == "left" else 0
        masks = torch.zeros((n, 1, h, w))
        if n:
            masks[:, :, :, : w // 2] = 1.0
        state["masks"], state["scores"] = masks, torch.full((n,), 0.9)
        return state


def test_package_model_encodes_a_frame_once_and_keeps_each_prompts_results():
    from evaltool.perception.segmenters.sam3 import _Sam3Package

    pkg = object.__new__(_Sam3Package)  # the adapter around the package, without a checkpoint to load
    pkg.processor, pkg._last = StatefulProcessor(), None
    seg = Sam3Segmenter(Sam3Segmenter.Config(image_size=32, batch_size=2, device="cpu"), model=pkg)
    out = seg.segment(_obs(), ("left", "sofa", "right"))
    # one image-encoder pass for the call's two batches, one decoder pass per label (the cost model)
    assert pkg.processor.encoded == 1 and pkg.processor.decoded == ["left", "sofa", "right"]
    # the state the processor mutates does not leak the last prompt's empty result into 'left'
    assert [s.label for s in out] == ["left"]
    seg.segment(_obs(), ("left",))
    assert pkg.processor.encoded == 1  # the same frame again: the embedding is reused
    other = _obs()
    other.rgb[:] = 0
    seg.segment(other, ("left",))
    assert pkg.processor.encoded == 2
