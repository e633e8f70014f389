"""ROS message -> arrays: ``sensor_msgs/Image``, ``CompressedImage`` and ``CameraInfo``.

Depth units follow the encoding: ``16UC1``/``mono16`` are millimetres (0 = invalid), ``32FC1`` metres.
``step`` (row padding) and ``is_bigendian`` are honoured.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from evaltool.data.observation import CameraIntrinsics
from evaltool.errors import LogError

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)
DEPTH_ENCODINGS = {"16UC1": ("u2", 0.001), "mono16": ("u2", 0.001), "32FC1": ("f4", None)}
COLOR_ENCODINGS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True), "mono8": (1, False)}


def _rows(msg: Any, bytes_per_px: int, where: str) -> np.ndarray:
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    h, w, step = int(msg.height), int(msg.width), int(msg.step) or int(msg.width) * bytes_per_px
    if step < w * bytes_per_px or data.size < step * h:
        raise LogError(f"{where}: {data.size} bytes do not hold {h}x{w} {msg.encoding} with step {step}")
    return data[: step * h].reshape(h, step)[:, : w * bytes_per_px]


def depth_from_image(msg: Any, where: str) -> np.ndarray:
    """(H, W) float32 metres from a depth ``sensor_msgs/Image``."""
    enc = str(msg.encoding)
    if enc not in DEPTH_ENCODINGS:
        raise LogError(f"{where}: unexpected depth encoding {enc!r} (expected {', '.join(DEPTH_ENCODINGS)})")
    kind, scale = DEPTH_ENCODINGS[enc]
    dtype = np.dtype((">" if msg.is_bigendian else "<") + kind)
    rows = np.ascontiguousarray(_rows(msg, dtype.itemsize, where))
    arr = rows.view(dtype).reshape(int(msg.height), int(msg.width))
    return (arr.astype(np.float32) * np.float32(scale)) if scale else arr.astype(np.float32)


def color_from_image(msg: Any, where: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a colour ``sensor_msgs/Image``."""
    enc = str(msg.encoding)
    if enc not in COLOR_ENCODINGS:
        raise LogError(f"{where}: unexpected colour encoding {enc!r} (expected {', '.join(COLOR_ENCODINGS)})")
    ch, bgr = COLOR_ENCODINGS[enc]
    img = _rows(msg, ch, where).reshape(int(msg.height), int(msg.width), ch)
    if ch == 1:
        return np.repeat(img, 3, axis=2)
    img = img[..., :3]
    return np.ascontiguousarray(img[..., ::-1] if bgr else img)


def from_compressed(msg: Any, where: str, depth: bool) -> np.ndarray:
    """Decode a ``CompressedImage``: colour (JPEG/PNG) or depth (16-bit PNG, ``compressedDepth`` too)."""
    import cv2

    fmt = str(msg.format)
    buf = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if "compressedDepth" in fmt:
        buf = buf[12:]  # image_transport's compressedDepth header (format, quantization)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR)
    if img is None:
        raise LogError(f"{where}: undecodable compressed image (format {fmt!r})")
    if depth:
        if img.dtype == np.uint16 and img.ndim == 2:
            return img.astype(np.float32) * np.float32(0.001)
        if img.dtype == np.float32 and img.ndim == 2:
            return img
        raise LogError(f"{where}: compressed depth decodes to {img.dtype} {img.shape}, expected 16-bit mm or 32-bit m")
    return np.ascontiguousarray(img[..., ::-1])


def intrinsics_from_info(msg: Any, where: str) -> CameraIntrinsics:
    """CameraIntrinsics from ``sensor_msgs/CameraInfo`` (ROS1 names the matrix ``K``, ROS2 ``k``)."""
    K = getattr(msg, "k", None)
    if K is None:
        K = getattr(msg, "K", None)
    K = np.asarray(K, dtype=float).reshape(-1)
    if K.size != 9 or K[0] <= 0 or K[4] <= 0:
        raise LogError(f"{where}: camera info without a valid K matrix ({K.tolist()})")
    return CameraIntrinsics(fx=float(K[0]), fy=float(K[4]), cx=float(K[2]), cy=float(K[5]), width=int(msg.width), height=int(msg.height))
