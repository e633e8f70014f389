"""The paper's egocentric transform and the three BEV representations (an ablation axis).

p_ego = R(-theta)(p - p_t), local +x forward, +y left; image pixel u = u0 - y_ego / rho,
v = v0 - x_ego / rho, so image up is forward and image left is left. "North" is the plane's +X2
(Habitat -Z, heading 0): north-up views are the same transform with theta = 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from evaltool.geometry.grid import GridFrame
from evaltool.registry import Registry


def to_egocentric(points, position, theta: float) -> np.ndarray:
    """(..., 2) plane points -> egocentric (x forward, y left) of an agent at ``position`` facing ``theta``."""
    d = np.asarray(points, dtype=float) - np.asarray(position, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def from_egocentric(ego, position, theta: float) -> np.ndarray:
    """Inverse of :func:`to_egocentric`: p = p_t + R(theta) p_ego."""
    e = np.asarray(ego, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    p = np.asarray(position, dtype=float)
    return np.stack([p[0] + c * e[..., 0] - s * e[..., 1], p[1] + s * e[..., 0] + c * e[..., 1]], axis=-1)


def ego_to_pixel(ego, rho: float, u0: float, v0: float) -> np.ndarray:
    """(..., 2) egocentric points -> (..., 2) image ``(u, v)``: u = u0 - y/rho, v = v0 - x/rho."""
    e = np.asarray(ego, dtype=float)
    return np.stack([u0 - e[..., 1] / rho, v0 - e[..., 0] / rho], axis=-1)


def pixel_to_ego(uv, rho: float, u0: float, v0: float) -> np.ndarray:
    """Inverse of :func:`ego_to_pixel`."""
    q = np.asarray(uv, dtype=float)
    return np.stack([(v0 - q[..., 1]) * rho, (u0 - q[..., 0]) * rho], axis=-1)


@dataclass(frozen=True)
class BEVTransform:
    """Plane <-> image of one rendered view.

    Attributes:
        center: plane point (m) drawn at pixel (u0, v0).
        theta: the direction (radians, plane) drawn as image up.
        meters_per_pixel: rho of the image (m / pixel).
        size: (width, height) of the image (pixels).
    """

    center: tuple[float, float]
    theta: float
    meters_per_pixel: float
    size: tuple[int, int]

    @property
    def u0(self) -> float:
        return (self.size[0] - 1) / 2.0

    @property
    def v0(self) -> float:
        return (self.size[1] - 1) / 2.0

    def plane_to_pixel(self, points) -> np.ndarray:
        return ego_to_pixel(to_egocentric(points, self.center, self.theta), self.meters_per_pixel, self.u0, self.v0)

    def pixel_to_plane(self, uv) -> np.ndarray:
        return from_egocentric(pixel_to_ego(uv, self.meters_per_pixel, self.u0, self.v0), self.center, self.theta)

    def plane_affine(self) -> np.ndarray:
        """2x3 matrix A with ``(u, v) = A @ (X2, Y2, 1)``."""
        o = self.plane_to_pixel(np.zeros(2))
        ex = self.plane_to_pixel(np.array([1.0, 0.0])) - o
        ey = self.plane_to_pixel(np.array([0.0, 1.0])) - o
        return np.array([[ex[0], ey[0], o[0]], [ex[1], ey[1], o[1]]])

    def grid_affine(self, frame: GridFrame) -> np.ndarray:
        """2x3 matrix taking grid image coordinates (x = col, y = row, cell centres) to ``(u, v)``."""
        r = frame.resolution
        G = np.array([[r, 0.0, frame.origin[0] + 0.5 * r], [0.0, r, frame.origin[1] + 0.5 * r], [0.0, 0.0, 1.0]])
        return self.plane_affine() @ G


#: signature of a view: (explored plane box (2, 2) or None, agent (2,), heading, size px, m/px) -> transform
ViewFactory = Callable[[np.ndarray | None, np.ndarray, float, tuple[int, int], float], BEVTransform]

#: the BEV representation ablation axis
BEV_VIEWS: Registry[ViewFactory] = Registry("BEV representation")

DEFAULT_VIEW = "agent_heading_up"


@BEV_VIEWS.register("agent_heading_up")
def agent_heading_up(box, agent, heading, size, mpp) -> BEVTransform:
    """Agent at the centre, its heading up (the paper's default)."""
    return BEVTransform((float(agent[0]), float(agent[1])), float(heading), mpp, size)


@BEV_VIEWS.register("agent_north_up")
def agent_north_up(box, agent, heading, size, mpp) -> BEVTransform:
    """Agent at the centre, plane +X2 up."""
    return BEVTransform((float(agent[0]), float(agent[1])), 0.0, mpp, size)


@BEV_VIEWS.register("global_north_up")
def global_north_up(box, agent, heading, size, mpp) -> BEVTransform:
    """The whole explored map (and the agent) fitted into the image, plane +X2 up."""
    a = np.asarray(agent, dtype=float)
    b = np.stack([a, a]) if box is None else np.vstack([np.asarray(box, dtype=float), a[None]])
    lo, hi = b.min(axis=0), b.max(axis=0)
    centre = (lo + hi) / 2.0
    # image width spans Y2 (left-right), height spans X2 (up-down); 5 % margin
    fit = max((hi[1] - lo[1]) / max(size[0] - 1, 1), (hi[0] - lo[0]) / max(size[1] - 1, 1)) * 1.05
    return BEVTransform((float(centre[0]), float(centre[1])), 0.0, max(mpp, fit), size)


def make_view(name: str, box, agent, heading: float, size: tuple[int, int], mpp: float) -> BEVTransform:
    return BEV_VIEWS.get(name)(box, np.asarray(agent, dtype=float), heading, size, mpp)
