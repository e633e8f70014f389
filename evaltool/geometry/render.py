"""The BEV image the decision maker receives (and a person looks at), drawn with OpenCV.

Layers (unknown, free, inflation margin, obstacle) are warped from the grid with one affine map
(nearest neighbour); trajectory, visited candidates, candidates with their ids, landmark labels
and the agent are drawn on top in image space, so text stays upright in every view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from evaltool.data.pose import habitat_to_plane
from evaltool.errors import GeometryError
from evaltool.geometry.candidates import Candidate, CandidateKind
from evaltool.geometry.egocentric import DEFAULT_VIEW, BEVTransform, make_view, to_egocentric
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
        radius: agent-centred views show this distance from the agent to the nearest image edge (m).
        fit_explored: agent-centred views instead zoom to show the whole explored area around the
            agent (never closer than ``radius`` / 4) (bool).
        meters_per_pixel: a fixed image rho (m / pixel) overriding ``radius`` and ``fit_explored``;
            ``None``: chosen by them. ``global_north_up`` always fits the explored map, zooming in at
            most to half a map cell per pixel.
        show_inflation: draw the inflation margin in its own colour (else as free).
        font_scale: OpenCV font scale of ids and labels (unitless).
        marker_radius: radius of the candidate id badges (pixels).
        scale_bar: draw a scale bar with its length in metres (bool).
    """

    view: str = DEFAULT_VIEW
    size: tuple[int, int] = (512, 512)
    radius: float = 5.0
    fit_explored: bool = False
    meters_per_pixel: float | None = None
    show_inflation: bool = True
    font_scale: float = 0.5
    marker_radius: int = 10
    scale_bar: bool = True

    def __post_init__(self):
        if len(self.size) != 2 or min(self.size) < 32:
            raise GeometryError(f"BEV size = {self.size!r}: expected (width, height) of at least 32 pixels each")
        if not self.radius > 0:
            raise GeometryError(f"BEV radius = {self.radius!r}: expected > 0 m")
        if self.meters_per_pixel is not None and not self.meters_per_pixel > 0:
            raise GeometryError(f"BEV meters_per_pixel = {self.meters_per_pixel!r}: expected > 0 m/pixel or None")
        if not self.font_scale > 0 or self.marker_radius < 3:
            raise GeometryError(f"BEV font_scale = {self.font_scale!r}, marker_radius = {self.marker_radius!r}: "
                                "expected > 0 and >= 3 pixels")


@dataclass(frozen=True)
class BEVRender:
    """An (H, W, 3) uint8 RGB image, the transform that placed plane points on it, and where each
    candidate's id badge was drawn (id -> (u, v) centre, pixels)."""

    image: np.ndarray
    transform: BEVTransform
    badges: dict[int, tuple[int, int]] = field(default_factory=dict)

    def save_png(self, path) -> Path:
        return save_png(self.image, path)


def _pt(uv) -> tuple[int, int]:
    return int(round(float(uv[0]))), int(round(float(uv[1])))


FONT = cv2.FONT_HERSHEY_SIMPLEX


class _Placer:
    """Places labels without overlap: each takes the first free box on rings around its anchor.

    Reserved boxes carry an owner; a label may cover its own owner's boxes (its anchor point)."""

    RINGS = (0, 16, 24, 34, 46, 60, 80)
    ANGLES = np.deg2rad(np.arange(0, 360, 30))

    def __init__(self, w: int, h: int):
        self.w, self.h = w, h
        self.boxes: list[tuple[tuple[int, int, int, int], object]] = []

    def reserve(self, x0: int, y0: int, x1: int, y1: int, owner: object = None) -> None:
        self.boxes.append(((x0, y0, x1, y1), owner))

    def _free(self, b, owner) -> bool:
        if b[0] < 0 or b[1] < 0 or b[2] >= self.w or b[3] >= self.h:
            return False
        return all(b[2] < o[0] or b[0] > o[2] or b[3] < o[1] or b[1] > o[3] for o, who in self.boxes
                   if who is None or who != owner)

    def inside(self, anchor, margin: int) -> tuple[int, int]:
        """``anchor`` moved onto the image (``margin`` px inside its border) when it lies outside."""
        return (int(np.clip(anchor[0], margin, self.w - 1 - margin)), int(np.clip(anchor[1], margin, self.h - 1 - margin)))

    def place(self, anchor, bw: int, bh: int, *, centred: bool, owner: object = None) -> tuple[int, int]:
        """Top-left of a ``bw`` x ``bh`` box near ``anchor`` (centred on it, or right of it), reserved."""
        ax, ay = anchor
        for r in self.RINGS:
            for a in (self.ANGLES if r else (0.0,)):
                cx, cy = ax + r * np.cos(a), ay - r * np.sin(a)
                x0 = int(round(cx - bw / 2)) if centred else int(round(cx + 6))
                y0 = int(round(cy - bh / 2))
                b = (x0, y0, x0 + bw, y0 + bh)
                if self._free(b, owner):
                    self.boxes.append((b, owner))
                    return x0, y0
        x0 = int(np.clip(ax - bw / 2, 0, max(self.w - bw - 1, 0)))
        y0 = int(np.clip(ay - bh / 2, 0, max(self.h - bh - 1, 0)))
        self.boxes.append(((x0, y0, x0 + bw, y0 + bh), owner))
        return x0, y0


def _label_box(img, text: str, x0: int, y0: int, color, scale: float) -> None:
    (tw, th), base = cv2.getTextSize(text, FONT, scale, 1)
    cv2.rectangle(img, (x0, y0), (x0 + tw + 4, y0 + th + base + 4), (255, 255, 255), -1)
    cv2.rectangle(img, (x0, y0), (x0 + tw + 4, y0 + th + base + 4), color, 1)
    cv2.putText(img, text, (x0 + 2, y0 + th + 2), FONT, scale, color, 1, cv2.LINE_AA)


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


def image_scale(cfg: RenderConfig, omap: ObstacleMap, agent_plane, heading: float) -> float:
    """The image rho (m / pixel) of ``cfg`` for this map and pose (see :class:`RenderConfig`)."""
    w, h = int(cfg.size[0]), int(cfg.size[1])
    if cfg.meters_per_pixel is not None:
        return float(cfg.meters_per_pixel)
    half = (min(w, h) - 1) / 2.0
    if cfg.view == "global_north_up":
        return omap.frame.resolution / 2.0  # a floor: the view zooms out to fit the explored map
    radius = cfg.radius
    box = explored_box(omap) if cfg.fit_explored else None
    if box is not None:
        corners = np.array([[box[0, 0], box[0, 1]], [box[0, 0], box[1, 1]], [box[1, 0], box[0, 1]], [box[1, 0], box[1, 1]]])
        theta = heading if cfg.view == "agent_heading_up" else 0.0
        ego = to_egocentric(corners, np.asarray(agent_plane, dtype=float), theta)
        fx, fy = np.abs(ego[:, 0]).max() / ((h - 1) / 2.0), np.abs(ego[:, 1]).max() / ((w - 1) / 2.0)
        return max(float(max(fx, fy)) * 1.05, cfg.radius / 4.0 / half)
    return radius / half


def _nice_length(target: float) -> float:
    for v in (0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0):
        if v >= target * 0.7:
            return v
    return 100.0


def _scale_bar(img, mpp: float, placer: _Placer, scale: float) -> None:
    h, w = img.shape[:2]
    length_m = _nice_length(0.2 * w * mpp)
    px = int(round(length_m / mpp))
    text = f"{length_m:g} m"
    (tw, th), _ = cv2.getTextSize(text, FONT, scale, 1)
    x0, y1 = 8, h - 8
    bw = max(px, tw) + 8
    cv2.rectangle(img, (x0 - 4, y1 - th - 18), (x0 - 4 + bw, y1 + 4), (255, 255, 255), -1)
    cv2.line(img, (x0, y1 - 4), (x0 + px, y1 - 4), (0, 0, 0), 3)
    for x in (x0, x0 + px):
        cv2.line(img, (x, y1 - 10), (x, y1), (0, 0, 0), 2)
    cv2.putText(img, text, (x0, y1 - 12), FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    placer.reserve(x0 - 4, y1 - th - 18, x0 - 4 + bw, y1 + 4)


def render_bev(omap: ObstacleMap, agent_plane, heading: float, candidates: Sequence[Candidate] = (),
               labels: Sequence[MapLabel] = (), config: RenderConfig | None = None) -> BEVRender:
    """Draw the map for an agent at ``agent_plane`` (2,) facing ``heading`` (radians).

    Candidate ids sit in badges at their positions; where badges would overlap, a badge moves to the
    nearest free spot and a thin line joins it to its point. Landmark labels are placed the same way,
    after the candidates; nothing is drawn over the scale bar or the agent."""
    cfg = config or RenderConfig()
    w, h = int(cfg.size[0]), int(cfg.size[1])
    mpp = image_scale(cfg, omap, agent_plane, heading)
    tf = make_view(cfg.view, explored_box(omap), agent_plane, heading, (w, h), mpp)
    codes = cv2.warpAffine(layer_codes(omap, cfg.show_inflation), tf.grid_affine(omap.frame), (w, h),
                           flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    img = np.ascontiguousarray(PALETTE[codes])
    placer = _Placer(w, h)
    if cfg.scale_bar:
        _scale_bar(img, tf.meters_per_pixel, placer, cfg.font_scale * 0.9)

    traj = omap.trajectory
    if len(traj) >= 2:
        uv = np.round(tf.plane_to_pixel(traj) * 16).astype(np.int32)
        cv2.polylines(img, [uv.reshape(-1, 1, 2)], False, TRAJECTORY_COLOR, 2, cv2.LINE_AA, shift=4)
    for p in tf.plane_to_pixel(omap.visited):
        x, y = _pt(p)
        cv2.drawMarker(img, (x, y), VISITED_COLOR, cv2.MARKER_TILTED_CROSS, 10, 2)
    a = np.asarray(agent_plane, dtype=float)
    au = _pt(tf.plane_to_pixel(a))
    tip = a + max(0.4, 14 * tf.meters_per_pixel) * np.array([np.cos(heading), np.sin(heading)])
    tu = _pt(tf.plane_to_pixel(tip))
    placer.reserve(min(au[0], tu[0]) - 6, min(au[1], tu[1]) - 6, max(au[0], tu[0]) + 6, max(au[1], tu[1]) + 6)

    r = cfg.marker_radius
    badges: dict[int, tuple[int, int]] = {}
    cand_uv = [_pt(tf.plane_to_pixel(c.plane)) for c in candidates]
    lab_uv = [_pt(tf.plane_to_pixel(habitat_to_plane(np.asarray(lab.center, dtype=float)))) for lab in labels]
    for k, (x, y) in enumerate(cand_uv):  # every anchor first, so no label covers another's point
        placer.reserve(x - 3, y - 3, x + 3, y + 3, owner=("c", k))
    for k, (x, y) in enumerate(lab_uv):
        placer.reserve(x - 6, y - 6, x + 6, y + 6, owner=("l", k))
    for k, cand in enumerate(candidates):
        x, y = cand_uv[k]
        color = VISITED_COLOR if cand.visited else KIND_COLORS[cand.kind]
        text = str(cand.id)
        (tw, th), _ = cv2.getTextSize(text, FONT, cfg.font_scale, 1)
        rad = max(r, tw // 2 + 4)
        on_image = 0 <= x < w and 0 <= y < h
        ax, ay = placer.inside((x, y), rad + 2)
        bx, by = placer.place((ax, ay), 2 * rad + 2, 2 * rad + 2, centred=True, owner=("c", k))
        cx, cy = bx + rad + 1, by + rad + 1
        badges[int(cand.id)] = (cx, cy)
        if not on_image:  # off the crop: a badge at the border with a tick pointing to where it lies
            d = np.array([x - cx, y - cy], dtype=float)
            d = d / max(float(np.hypot(*d)), 1e-9)
            cv2.arrowedLine(img, (cx, cy), (int(cx + d[0] * (rad + 8)), int(cy + d[1] * (rad + 8))), color, 2,
                            cv2.LINE_AA, tipLength=0.5)
        elif abs(cx - x) + abs(cy - y) > 2:
            cv2.line(img, (x, y), (cx, cy), color, 1, cv2.LINE_AA)
            cv2.circle(img, (x, y), 3, color, -1, cv2.LINE_AA)
        cv2.circle(img, (cx, cy), rad, color, -1, cv2.LINE_AA)
        cv2.circle(img, (cx, cy), rad, (255, 255, 255), 1, cv2.LINE_AA)
        cv2.putText(img, text, (cx - tw // 2, cy + th // 2), FONT, cfg.font_scale, (255, 255, 255), 1, cv2.LINE_AA)
    for k, lab in enumerate(labels):
        color = tuple(int(c) for c in lab.color)
        x, y = lab_uv[k]
        if not (0 <= x < w and 0 <= y < h):
            continue  # landmarks outside the crop are listed in the prompt, not drawn
        cv2.drawMarker(img, (x, y), color, cv2.MARKER_DIAMOND, 12, 2)
        (tw, th), base = cv2.getTextSize(lab.label, FONT, cfg.font_scale, 1)
        bx, by = placer.place((x, y), tw + 4, th + base + 4, centred=False, owner=("l", k))
        if abs(bx - (x + 6)) > 2 or abs(by + (th + base + 4) / 2 - y) > 2:
            cv2.line(img, (x, y), (bx, by + (th + base + 4) // 2), color, 1, cv2.LINE_AA)
        _label_box(img, lab.label, bx, by, color, cfg.font_scale)
    cv2.arrowedLine(img, au, tu, AGENT_COLOR, 2, cv2.LINE_AA, tipLength=0.35)
    cv2.circle(img, au, 4, AGENT_COLOR, -1, cv2.LINE_AA)
    return BEVRender(img, tf, badges)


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
