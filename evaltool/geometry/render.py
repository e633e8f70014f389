"""The BEV image the decision maker receives (and a person looks at), drawn with OpenCV.

Layers (unknown, free, inflation margin, obstacle) are warped from the grid with one affine map
(nearest neighbour); trajectory, visited candidates, candidates with their ids, landmark labels
and the agent are drawn on top in image space, so text stays upright in every view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError
from evaltool.geometry.candidates import Candidate, CandidateKind
from evaltool.geometry.egocentric import DEFAULT_VIEW, BEVTransform, make_view
from evaltool.geometry.obstacle_map import ObstacleMap

#: RGB of the layer codes 0 unknown, 1 free, 2 inflation margin, 3 obstacle
PALETTE = np.array([[128, 128, 128], [255, 255, 255], [215, 225, 240], [30, 30, 30]], dtype=np.uint8)
KIND_COLORS = {
    CandidateKind.FRONTIER: (0, 160, 0),
    CandidateKind.LOCAL_FRONT: (0, 90, 230),
    CandidateKind.LOCAL_LEFT: (230, 120, 0),
    CandidateKind.LOCAL_RIGHT: (170, 0, 200),
}
TRAJECTORY_COLOR = (40, 110, 255)
VISITED_COLOR = (110, 110, 110)
AGENT_COLOR = (220, 0, 0)


@dataclass(frozen=True)
class MapLabel:
    """A landmark to draw: its label and centre (3,) in the Habitat frame (m); RGB colour."""

    label: str
    center: np.ndarray
    color: tuple[int, int, int] = (200, 30, 30)


@dataclass(frozen=True)
class RenderConfig:
    """How the BEV image is drawn.

    Attributes:
        view: the representation, a name of ``BEV_VIEWS`` (``agent_heading_up`` default,
            ``agent_north_up``, ``global_north_up``).
        size: (width, height) of the image (pixels).
        meters_per_pixel: image rho (m / pixel); ``None`` = the map resolution. ``global_north_up``
            zooms out further when the explored map does not fit.
        show_inflation: draw the inflation margin in its own colour (else as free).
        font_scale: OpenCV font scale of ids and labels (unitless).
        marker_radius: radius of candidate markers (pixels).
    """

    view: str = DEFAULT_VIEW
    size: tuple[int, int] = (512, 512)
    meters_per_pixel: float | None = None
    show_inflation: bool = True
    font_scale: float = 0.45
    marker_radius: int = 9


@dataclass(frozen=True)
class BEVRender:
    """An (H, W, 3) uint8 RGB image and the transform that placed plane points on it."""

    image: np.ndarray
    transform: BEVTransform

    def save_png(self, path) -> Path:
        return save_png(self.image, path)


def _pt(uv) -> tuple[int, int]:
    return int(round(float(uv[0]))), int(round(float(uv[1])))


def _text(img, text: str, org, color, scale: float) -> None:
    h, w = img.shape[:2]
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x = int(np.clip(org[0], 0, max(w - tw, 0)))
    y = int(np.clip(org[1], th, h - 1))
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 3, cv2.LINE_AA)
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


def layer_codes(omap: ObstacleMap, show_inflation: bool = True) -> np.ndarray:
    """(H, W) uint8 codes of the grid: 0 unknown, 1 free, 2 inflation margin, 3 obstacle."""
    codes = omap.free.astype(np.uint8)
    if show_inflation:
        codes[omap.free & omap.inflated] = 2
    codes[omap.obstacles] = 3
    return codes


def explored_box(omap: ObstacleMap) -> np.ndarray | None:
    """(2, 2) plane box of the explored cells, or ``None``."""
    rr, cc = np.nonzero(omap.explored)
    if rr.size == 0:
        return None
    corners = omap.frame.to_plane(np.array([[rr.min(), cc.min()], [rr.max(), cc.max()]]))
    return np.stack([corners.min(axis=0), corners.max(axis=0)])


def render_bev(omap: ObstacleMap, agent_plane, heading: float, candidates: Sequence[Candidate] = (),
               labels: Sequence[MapLabel] = (), config: RenderConfig | None = None) -> BEVRender:
    """Draw the map for an agent at ``agent_plane`` (2,) facing ``heading`` (radians)."""
    cfg = config or RenderConfig()
    w, h = int(cfg.size[0]), int(cfg.size[1])
    mpp = cfg.meters_per_pixel or omap.frame.resolution
    tf = make_view(cfg.view, explored_box(omap), agent_plane, heading, (w, h), mpp)
    codes = cv2.warpAffine(layer_codes(omap, cfg.show_inflation), tf.grid_affine(omap.frame), (w, h),
                           flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    img = np.ascontiguousarray(PALETTE[codes])

    traj = omap.trajectory
    if len(traj) >= 2:
        uv = np.round(tf.plane_to_pixel(traj) * 16).astype(np.int32)
        cv2.polylines(img, [uv.reshape(-1, 1, 2)], False, TRAJECTORY_COLOR, 2, cv2.LINE_AA, shift=4)
    for p in tf.plane_to_pixel(omap.visited):
        x, y = _pt(p)
        cv2.drawMarker(img, (x, y), VISITED_COLOR, cv2.MARKER_TILTED_CROSS, 10, 2)
    for lab in labels:
        uv = tf.plane_to_pixel(habitat_to_plane(np.asarray(lab.center, dtype=float)))
        x, y = _pt(uv)
        cv2.drawMarker(img, (x, y), tuple(int(c) for c in lab.color), cv2.MARKER_DIAMOND, 12, 2)
        _text(img, lab.label, (x + 8, y - 6), tuple(int(c) for c in lab.color), cfg.font_scale)
    for cand in candidates:
        x, y = _pt(tf.plane_to_pixel(cand.plane))
        color = VISITED_COLOR if cand.visited else KIND_COLORS[cand.kind]
        cv2.circle(img, (x, y), cfg.marker_radius, color, -1, cv2.LINE_AA)
        text = str(cand.id)
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, cfg.font_scale, 1)
        cv2.putText(img, text, (x - tw // 2, y + th // 2), cv2.FONT_HERSHEY_SIMPLEX, cfg.font_scale,
                    (255, 255, 255), 1, cv2.LINE_AA)
    a = np.asarray(agent_plane, dtype=float)
    tip = a + 0.4 * np.array([np.cos(heading), np.sin(heading)])
    cv2.arrowedLine(img, _pt(tf.plane_to_pixel(a)), _pt(tf.plane_to_pixel(tip)), AGENT_COLOR, 2, cv2.LINE_AA,
                    tipLength=0.4)
    cv2.circle(img, _pt(tf.plane_to_pixel(a)), 4, AGENT_COLOR, -1, cv2.LINE_AA)
    return BEVRender(img, tf)


def save_png(image: np.ndarray, path) -> Path:
    """Write an RGB (or grey) uint8 image as PNG; the folder must exist."""
    p = Path(path)
    arr = np.asarray(image)
    bgr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR) if arr.ndim == 3 else arr
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(bgr))
    if not ok:
        raise GeometryError(f"could not encode a {arr.shape} {arr.dtype} image as PNG", path=p)
    try:
        p.write_bytes(buf.tobytes())
    except OSError as exc:
        raise GeometryError(f"could not write the PNG: {exc.strerror}", path=p) from None
    return p
