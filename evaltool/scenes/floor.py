"""Floor heights of a loaded mesh, estimated from its upward-facing triangles.

The heights (y, Habitat frame) of faces whose normal is within ``acos(up_cos)`` of +Y are
histogrammed, weighted by area. The lowest bin holding at least ``min_level_fraction`` of the
largest bin's area (and ``min_area`` m^2) is the ground floor; a higher bin starts another level only
``min_level_separation`` m or more above the previous one, so table tops and beds never count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaltool.errors import SceneError
from evaltool.scenes.validate import triangle_areas_normals


@dataclass(frozen=True)
class FloorConfig:
    """Floor estimation.

    Attributes:
        up_cos: minimum cosine between a face normal and +Y for the face to count as floor.
        bin_size: histogram bin (m).
        min_area: least upward-facing area (m^2) a level needs.
        min_level_fraction: least share of the largest bin's area (0-1) a level needs.
        min_level_separation: least height (m) between two floor levels.
    """

    up_cos: float = 0.95
    bin_size: float = 0.05
    min_area: float = 2.0
    min_level_fraction: float = 0.25
    min_level_separation: float = 2.0


def estimate_floor_heights(
    vertices: np.ndarray, faces: np.ndarray, *, config: FloorConfig = FloorConfig(), path: object | None = None
) -> tuple[float, ...]:
    """Floor levels (m, y) from lowest to highest.

    Raises:
        SceneError: no upward-facing area large enough to be a floor (the message names ``path``).
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    areas, normals = triangle_areas_normals(v, f)
    up = normals[:, 1] >= config.up_cos
    total_up = float(areas[up].sum())
    if total_up < config.min_area:
        raise SceneError(
            f"mesh has no floor: {total_up:.2f} m^2 of upward-facing triangles (need {config.min_area} m^2; "
            "is the up axis right?)",
            path=path,
        )
    heights = v[f[up]].mean(axis=1)[:, 1]
    w = areas[up]
    lo = np.floor(heights.min() / config.bin_size) * config.bin_size
    edges = np.arange(lo, heights.max() + 2 * config.bin_size, config.bin_size)
    hist, edges = np.histogram(heights, bins=edges, weights=w)
    # a level is a 3-bin window: scanned floors are not perfectly flat
    window = np.convolve(hist, np.ones(3), mode="same")
    need = max(config.min_area, config.min_level_fraction * float(window.max()))
    levels: list[float] = []
    for i in np.flatnonzero(window >= need):
        centre = 0.5 * (edges[i] + edges[i + 1])
        if levels and centre - levels[-1] < config.min_level_separation:
            continue
        # refine: area-weighted mean height of the faces inside the window
        sel = (heights >= edges[max(i - 1, 0)]) & (heights < edges[min(i + 2, len(edges) - 1)])
        levels.append(float(np.average(heights[sel], weights=w[sel])))
    if not levels:
        raise SceneError(f"mesh has no floor: no level reaches {need:.2f} m^2 of upward-facing area", path=path)
    return tuple(levels)
