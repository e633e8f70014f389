"""A top-down picture of one episode: the predicted path against the reference path, the start, the goal
with its success radius, over the navigable map where the scene is known (as evo's ``--plot`` draws
trajectories). Drawing only: callers give arrays (``evaltool.runs.plots`` reads run folders).

Axes are Habitat metres seen from above: x to the right, -z up (heading 0, facing -Z, points up).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: the PNG's Software text: what marks a picture as written by ``evaltool plot``
SOFTWARE = "evaltool plot"


@dataclass(frozen=True)
class TopDownMap:
    """A navigable grid on the plane (``evaltool.sim.navigable.NavigableMap``'s ``grid`` and frame)."""

    grid: np.ndarray  # (rows, cols) bool
    origin: tuple[float, float]  # plane coordinates (-z, -x) of the corner of cell (0, 0)
    resolution: float

    def image_and_extent(self) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """The grid as an image in the picture's axes (x right, -z up) and its extent (left, right, bottom,
        top). Plane X2 = -z runs along the grid's columns, Y2 = -x along its rows."""
        rows, cols = self.grid.shape
        image = self.grid.T[:, ::-1]  # vertical: columns (-z up); horizontal: rows reversed (x = -Y2 right)
        x0 = -(self.origin[1] + rows * self.resolution)
        extent = (x0, -self.origin[1], self.origin[0], self.origin[0] + cols * self.resolution)
        return image, extent


@dataclass(frozen=True)
class EpisodePicture:
    """What one picture shows: Habitat (N, 3) paths, the goal and its radius, a title and a caption."""

    episode_id: str
    predicted: np.ndarray
    reference: np.ndarray | None
    start: np.ndarray
    start_heading: float
    goal: np.ndarray
    success_distance: float
    title: str
    caption: str = ""
    map: TopDownMap | None = None


def _xy(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return p[:, 0], -p[:, 2]


def draw_episode(picture: EpisodePicture, path: str | Path) -> Path:
    """Write the picture as a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Patch

    caption = textwrap.wrap(picture.caption, 120)
    fig, ax = plt.subplots(figsize=(6.4, 6.4 + 0.13 * len(caption)), dpi=110)
    if picture.map is not None:
        image, extent = picture.map.image_and_extent()
        ax.imshow(np.where(image, 0.86, 1.0), cmap="gray", vmin=0.0, vmax=1.0, origin="lower", extent=extent,
                  interpolation="nearest", zorder=0)
    gx, gy = _xy(picture.goal)
    ax.add_patch(Circle((gx[0], gy[0]), picture.success_distance, fill=True, alpha=0.12, color="tab:red", zorder=1))
    ax.add_patch(Circle((gx[0], gy[0]), picture.success_distance, fill=False, ls="--", lw=1.2, color="tab:red", zorder=2,
                        label=f"success radius {picture.success_distance:g} m"))
    if picture.reference is not None and len(picture.reference):
        rx, ry = _xy(picture.reference)
        ax.plot(rx, ry, "--", color="tab:green", lw=2.2, label="reference path", zorder=3)
    px, py = _xy(picture.predicted)
    ax.plot(px, py, "-", color="tab:blue", lw=1.8, label="predicted path", zorder=4)
    ax.plot(px[-1:], py[-1:], "s", color="tab:blue", ms=9, mec="black", label="end", zorder=6)
    sx, sy = _xy(picture.start)
    # heading 0 faces -Z (up in the picture); a positive heading turns left
    dx, dy = -np.sin(picture.start_heading), np.cos(picture.start_heading)
    ax.plot(sx, sy, "o", color="black", ms=9, label="start", zorder=6)
    ax.annotate("", xy=(sx[0] + 0.6 * dx, sy[0] + 0.6 * dy), xytext=(sx[0], sy[0]),
                arrowprops={"arrowstyle": "->", "color": "black", "lw": 1.5}, zorder=6)
    ax.plot(gx, gy, "*", color="tab:red", ms=16, mec="black", label="goal", zorder=6)
    shown = [picture.predicted.reshape(-1, 3), picture.goal.reshape(-1, 3), picture.start.reshape(-1, 3)]
    if picture.reference is not None and len(picture.reference):
        shown.append(picture.reference.reshape(-1, 3))
    xs, ys = _xy(np.concatenate(shown))
    pad = picture.success_distance + 1.0
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("-z (m)")
    ax.set_title(picture.title, fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    if picture.map is not None:
        handles.append(Patch(color="0.86", label="navigable"))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.grid(True, lw=0.3, alpha=0.5)
    bottom = 0.02 * len(caption) / (1 + 0.02 * len(caption))
    if caption:
        fig.text(0.01, 0.005, "\n".join(caption), fontsize=7, color="0.3", ha="left", va="bottom")
    fig.tight_layout(rect=(0, bottom, 1, 1))
    out = Path(path)
    fig.savefig(out, metadata={"Software": SOFTWARE})
    plt.close(fig)
    return out


def is_episode_picture(path: str | Path) -> bool:
    """Whether ``path`` is a PNG that :func:`draw_episode` wrote (its Software text chunk, near the start)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return head.startswith(b"\x89PNG") and b"Software\x00" + SOFTWARE.encode() in head
