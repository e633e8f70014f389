"""``sam3``: an adapter for SAM 3 (open-vocabulary segmentation from a text prompt), in torch.

The only module of the toolkit that imports torch, and only when a ``sam3`` segmenter is built. The
model comes from the ``sam3`` package when installed, loaded from the local ``checkpoint`` file
(never downloaded at run time); one text prompt per label. The adapter's own plumbing, tested with
a small torch module in place of SAM 3:

- pre-processing: the RGB frame (H, W, 3) uint8 -> float (1, 3, S, S), resized to ``image_size``
  (bilinear), normalised by ``mean`` / ``std``;
- batching: the prompts go through the model ``batch_size`` at a time (the image repeated); the
  ``sam3`` package's model encodes the frame once per call and decodes each prompt against that
  embedding (one image-encoder pass + one prompt-decoder pass per label: the cost model of
  :data:`evaltool.metrics.perception.COST_MODEL`), and its wall seconds are the measured cost;
- the model protocol: ``model(images (B, 3, S, S), prompts: list[str]) -> (mask_logits (B, Q, h, w),
  scores (B, Q))``, Q instances per prompt (padding scored 0);
- post-processing: logits upsampled to the RGB size (bilinear), ``sigmoid > mask_threshold``,
  instances with ``score >= score_threshold`` kept, then resampled from RGB to depth pixels through
  the two cameras' intrinsics (:func:`~evaltool.perception.segmenters.resample_mask`);
- device: ``auto`` (CUDA when available, else CPU), ``cpu`` or ``cuda``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaltool.errors import ConfigError, PerceptionError
from evaltool.perception.segmenters import SEGMENTERS, Segment, Segmenter, resample_mask

DEVICES = ("auto", "cpu", "cuda")


@dataclass(frozen=True)
class Sam3Config:
    """Attributes:
    checkpoint: local path of the SAM 3 checkpoint file (required; never downloaded).
    device: ``auto``, ``cpu`` or ``cuda``.
    image_size: side the RGB frame is resized to before the model (pixels).
    batch_size: prompts per forward pass (count).
    mask_threshold: probability above which a pixel is in the mask (0-1).
    score_threshold: least instance score kept (0-1).
    mean, std: per-channel normalisation of the [0, 1] image.
    """

    checkpoint: str = ""
    device: str = "auto"
    image_size: int = 1008
    batch_size: int = 4
    mask_threshold: float = 0.5
    score_threshold: float = 0.5
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.5, 0.5, 0.5)

    def __post_init__(self):
        if self.device not in DEVICES:
            raise ConfigError(f"segmenter_config.device = {self.device!r}: expected one of {', '.join(DEVICES)}")
        for name in ("image_size", "batch_size"):
            if getattr(self, name) < 1:
                raise ConfigError(f"segmenter_config.{name} = {getattr(self, name)!r}: expected >= 1")
        for name in ("mask_threshold", "score_threshold"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"segmenter_config.{name} = {getattr(self, name)!r}: expected a value in [0, 1]")
        if any(s <= 0 for s in self.std):
            raise ConfigError(f"segmenter_config.std = {list(self.std)}: expected values > 0")


def choose_device(name: str) -> str:
    """``auto`` -> ``cuda`` when torch sees a GPU, else ``cpu``; ``cuda`` without one is an error."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise PerceptionError("segmenter_config.device = 'cuda' but torch sees no CUDA device")
    return name


class _Sam3Package:
    """The ``sam3`` package's image model behind the adapter's model protocol."""

    def __init__(self, checkpoint: str, device: str):
        path = Path(checkpoint)
        if not checkpoint or not path.is_file():
            raise PerceptionError(f"segmenter 'sam3' needs segmenter_config.checkpoint, a local checkpoint file; "
                                  f"{checkpoint!r} is not one (nothing is downloaded at run time)")
        try:
            from sam3.model.sam3_image_processor import Sam3Processor
            from sam3.model_builder import build_sam3_image_model
        except ImportError:
            raise PerceptionError("segmenter 'sam3' needs the sam3 package (pip install sam3); it is not installed") from None
        model = build_sam3_image_model(checkpoint_path=str(path), load_from_HF=False, device=device)
        self.processor = Sam3Processor(model)
        self._last = None  # (image, processor state) of the last frame encoded

    def __call__(self, images, prompts):
        import torch
        from PIL import Image

        img = images[0].permute(1, 2, 0).clamp(0, 1).mul(255).byte().cpu().numpy()
        # one image-encoder pass per frame: the batches of one call reuse the embedding (the cost model)
        if self._last is None or self._last[0].shape != img.shape or not np.array_equal(self._last[0], img):
            self._last = (img, self.processor.set_image(Image.fromarray(img)))
        state = self._last[1]
        outs = []
        for p in prompts:  # the processor writes its results into the state: keep each prompt's own
            o = self.processor.set_text_prompt(state=state, prompt=p)
            outs.append({"masks": o["masks"], "scores": o["scores"]})
        q = max([1, *(len(o["scores"]) for o in outs)])
        h, w = img.shape[:2]
        logits = torch.full((len(prompts), q, h, w), -10.0)
        scores = torch.zeros((len(prompts), q))
        for i, o in enumerate(outs):
            n = len(o["scores"])
            if n:
                m = torch.as_tensor(o["masks"]).reshape(n, -1, *o["masks"].shape[-2:])[:, 0].float()
                m = torch.nn.functional.interpolate(m[None], size=(h, w), mode="nearest")[0]
                logits[i, :n] = m * 20.0 - 10.0
                scores[i, :n] = torch.as_tensor(o["scores"]).float().cpu()
        return logits, scores


@SEGMENTERS.register("sam3")
class Sam3Segmenter(Segmenter):
    name = "sam3"
    Config = Sam3Config
    privileged = False
    stand_ins = ()

    def __init__(self, config: Sam3Config | None = None, *, model=None):
        super().__init__(config)
        self.device = choose_device(self.config.device)
        self._model = model
        if self._model is not None and hasattr(self._model, "to"):
            self._model = self._model.to(self.device)

    @property
    def model(self):
        if self._model is None:
            self._model = _Sam3Package(self.config.checkpoint, self.device)
        return self._model

    def input_image(self, obs):
        return obs.rgb if obs.rgb is not None else obs.depth

    def preprocess(self, rgb: np.ndarray):
        """(H, W, 3) uint8 -> (1, 3, S, S) float on the device."""
        import torch

        a = np.asarray(rgb)
        if a.ndim != 3 or a.shape[2] != 3:
            raise PerceptionError(f"segmenter 'sam3': expected an RGB image (H, W, 3), found shape {a.shape}")
        x = torch.from_numpy(np.ascontiguousarray(a)).to(self.device).permute(2, 0, 1)[None].float() / 255.0
        s = self.config.image_size
        x = torch.nn.functional.interpolate(x, size=(s, s), mode="bilinear", align_corners=False)
        mean = torch.tensor(self.config.mean, device=self.device).view(1, 3, 1, 1)
        std = torch.tensor(self.config.std, device=self.device).view(1, 3, 1, 1)
        return (x - mean) / std

    def postprocess(self, logits, scores, rgb_shape: tuple[int, int]):
        """(B, Q, h, w) logits, (B, Q) scores -> per prompt a list of ((H, W) bool mask at RGB size, score)."""
        import torch

        up = torch.nn.functional.interpolate(logits.float(), size=rgb_shape, mode="bilinear", align_corners=False)
        masks = (torch.sigmoid(up) > self.config.mask_threshold).cpu().numpy()
        sc = scores.float().cpu().numpy()
        out = []
        for b in range(masks.shape[0]):
            keep = [(masks[b, q], float(sc[b, q])) for q in range(masks.shape[1])
                    if sc[b, q] >= self.config.score_threshold and masks[b, q].any()]
            out.append(keep)
        return out

    def segment(self, obs, labels: tuple[str, ...]) -> list[Segment]:
        import torch

        if obs.rgb is None:
            raise PerceptionError("segmenter 'sam3' needs the RGB image (the run renders none)")
        rgb_intr = obs.extras.get("rgb_intrinsics", obs.intrinsics)
        x = self.preprocess(obs.rgb)
        out: list[Segment] = []
        bs = self.config.batch_size
        with torch.inference_mode():
            for i in range(0, len(labels), bs):
                batch = list(labels[i:i + bs])
                logits, scores = self.model(x.expand(len(batch), -1, -1, -1), batch)
                if tuple(logits.shape[:2]) != tuple(scores.shape) or logits.shape[0] != len(batch):
                    raise PerceptionError(f"segmenter 'sam3': the model returned logits {tuple(logits.shape)} and "
                                          f"scores {tuple(scores.shape)} for {len(batch)} prompts")
                for label, insts in zip(batch, self.postprocess(logits, scores, obs.rgb.shape[:2]), strict=True):
                    for mask, score in insts:
                        out.append(Segment(label, score, resample_mask(mask, rgb_intr, obs.intrinsics)))
        return out
