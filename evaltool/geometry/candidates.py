"""Hybrid candidates C_t = C_F u C_L: frontier and local directional waypoints, and the candidate-set axis.

Every candidate lies on a navigable cell connected to the agent (8-connected, outside the
inflation), so A* can reach it. Ids are small integers; with a :class:`CandidateIds` kept across
decisions a candidate keeps its id while a same-kind candidate of the previous decision lies
within ``id_match_radius``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from evaltool.data.pose import plane_to_habitat
from evaltool.errors import GeometryError
from evaltool.geometry.astar import nearest_cell
from evaltool.geometry.config import CandidateConfig
from evaltool.geometry.obstacle_map import ObstacleMap
from evaltool.registry import Registry


class CandidateKind(str, Enum):
    FRONTIER = "frontier"
    LOCAL_LEFT = "local-left"
    LOCAL_FRONT = "local-front"
    LOCAL_RIGHT = "local-right"


#: offset sign of each local kind (times phi)
LOCAL_OFFSETS = {CandidateKind.LOCAL_FRONT: 0.0, CandidateKind.LOCAL_LEFT: 1.0, CandidateKind.LOCAL_RIGHT: -1.0}


@dataclass(frozen=True)
class Candidate:
    """One waypoint offered to the decision maker.

    Attributes:
        id: small integer shown on the BEV render.
        kind: frontier, local-left, local-front or local-right.
        cell: (row, col) in the map's frame at generation time.
        plane: (2,) plane position (m).
        position: (3,) Habitat position (m) at the map's floor height.
        projected: a local candidate moved off an obstacle / disconnected cell to the nearest free one.
        size: frontier component size (cells); 0 for local candidates.
        visited: within ``visited_radius`` of a candidate visited before.
    """

    id: int
    kind: CandidateKind
    cell: tuple[int, int]
    plane: np.ndarray
    position: np.ndarray
    projected: bool = False
    size: int = 0
    visited: bool = False


@dataclass(frozen=True)
class _Raw:
    kind: CandidateKind
    cell: tuple[int, int]
    plane: np.ndarray
    projected: bool = False
    size: int = 0


@dataclass(frozen=True)
class NavContext:
    """What every generator needs, computed once per decision."""

    omap: ObstacleMap
    agent_plane: np.ndarray
    heading: float
    agent_cell: tuple[int, int]
    reachable: np.ndarray


def navigation_context(omap: ObstacleMap, agent_plane, heading: float, snap_radius: float) -> NavContext:
    """Agent cell (snapped to the nearest navigable cell) and the navigable region connected to it."""
    nav = omap.navigable
    p = np.asarray(agent_plane, dtype=float).reshape(2)
    cell = omap.frame.to_cell(p)
    snapped = nearest_cell(nav, cell, snap_radius / omap.frame.resolution)
    if snapped is None:
        raise GeometryError(
            f"agent at plane {p.round(3).tolist()} (cell {cell.tolist()}) has no navigable cell within {snap_radius} m"
        )
    reach = omap.components().reachable_from(snapped)
    return NavContext(omap, p, float(heading), snapped, reach)


def frontier_candidates(ctx: NavContext, cfg: CandidateConfig) -> list[_Raw]:
    """One representative per frontier component of at least ``min_frontier_size``, nearest first."""
    omap = ctx.omap
    rho = omap.frame.resolution
    # everything below happens inside the window of the reachable cells (frontier cells are
    # reachable ones), widened by one cell for the unknown neighbour test and by the clearance
    # threshold plus a margin for the distance transform: a clearance below the threshold is then
    # the whole-map value, and one above it stays above it (the values decide nothing else)
    shape = omap.frame.shape
    box = omap.components().box
    margin = int(np.ceil(cfg.frontier_clearance / rho)) + 4
    win = box.grow(margin, shape)
    sl = win.slices
    reach = ctx.reachable[sl]
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    near_unknown = cv2.dilate(omap.unknown[sl].astype(np.uint8), cross, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    frontier = (reach & near_unknown.astype(bool)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(frontier, connectivity=8)
    min_cells = int(np.ceil(cfg.min_frontier_size / rho - 1e-9))
    keep = np.nonzero(stats[1:, cv2.CC_STAT_AREA] >= max(min_cells, 1))[0] + 1
    if keep.size == 0:
        return []
    clearance = cv2.distanceTransform((~omap.obstacles[sl]).astype(np.uint8), cv2.DIST_L2, 5) * rho
    rr, cc = np.nonzero(np.isin(labels, keep))
    lab = labels[rr, cc]
    clear_all = clearance[rr, cc]
    rr, cc = rr + win.r0, cc + win.c0
    order = np.argsort(lab, kind="stable")
    rr, cc, lab, clear_all = rr[order], cc[order], lab[order], clear_all[order]
    splits = np.nonzero(np.diff(lab))[0] + 1
    out = []
    for r, c, clear in zip(np.split(rr, splits), np.split(cc, splits), np.split(clear_all, splits), strict=True):
        d2 = (r - r.mean()) ** 2 + (c - c.mean()) ** 2
        ok = clear >= cfg.frontier_clearance
        i = int(np.argmin(np.where(ok, d2, np.inf))) if ok.any() else int(np.argmax(clear))
        cell = (int(r[i]), int(c[i]))
        out.append(_Raw(CandidateKind.FRONTIER, cell, omap.frame.to_plane(cell), size=int(r.size)))
    out.sort(key=lambda x: float(np.hypot(*(x.plane - ctx.agent_plane))))
    return out


def local_candidates(ctx: NavContext, cfg: CandidateConfig, kinds) -> list[_Raw]:
    """l_i = p_t + d_l [cos(theta + phi_i), sin(theta + phi_i)], projected or dropped when not reachable."""
    omap = ctx.omap
    rho = omap.frame.resolution
    phi = np.deg2rad(cfg.local_angle_deg)
    out: list[_Raw] = []
    for kind in kinds:
        a = ctx.heading + LOCAL_OFFSETS[kind] * phi
        target = ctx.agent_plane + cfg.local_distance * np.array([np.cos(a), np.sin(a)])
        cell = omap.frame.to_cell(target)
        if omap.frame.contains(cell) and ctx.reachable[cell[0], cell[1]]:
            raw = _Raw(kind, (int(cell[0]), int(cell[1])), target)
        else:
            near = nearest_cell(ctx.reachable, cell, cfg.max_projection / rho)
            if near is None:
                continue
            raw = _Raw(kind, near, omap.frame.to_plane(near), projected=True)
        if np.hypot(*(raw.plane - ctx.agent_plane)) < cfg.min_local_distance:
            continue
        if any(o.cell == raw.cell for o in out):
            continue
        out.append(raw)
    return out


@dataclass(frozen=True)
class CandidateGenerator:
    """A candidate set of the ablation axis: frontiers or not, and which local kinds."""

    frontier: bool
    local_kinds: tuple[CandidateKind, ...]

    def __call__(self, ctx: NavContext, cfg: CandidateConfig) -> list[_Raw]:
        local = local_candidates(ctx, cfg, self.local_kinds) if self.local_kinds else []
        return local + (frontier_candidates(ctx, cfg) if self.frontier else [])


K = CandidateKind
#: the candidate-set ablation axis
CANDIDATE_SETS: Registry[CandidateGenerator] = Registry("candidate generator", base=CandidateGenerator)
CANDIDATE_SETS.add("frontier", CandidateGenerator(True, ()))
CANDIDATE_SETS.add("local", CandidateGenerator(False, (K.LOCAL_FRONT, K.LOCAL_LEFT, K.LOCAL_RIGHT)))
CANDIDATE_SETS.add("frontier+front", CandidateGenerator(True, (K.LOCAL_FRONT,)))
CANDIDATE_SETS.add("frontier+front+sides", CandidateGenerator(True, (K.LOCAL_FRONT, K.LOCAL_LEFT, K.LOCAL_RIGHT)))
DEFAULT_CANDIDATE_SET = "frontier+front+sides"


class CandidateIds:
    """Keeps candidate ids stable from one decision to the next (one instance per episode)."""

    def __init__(self, match_radius: float):
        self.match_radius = float(match_radius)
        self._previous: list[tuple[int, CandidateKind, np.ndarray]] = []

    def assign(self, raws: list[_Raw]) -> list[int]:
        ids: list[int | None] = [None] * len(raws)
        taken: set[int] = set()
        for i, raw in enumerate(raws):
            best, best_d = None, self.match_radius
            for pid, kind, plane in self._previous:
                d = float(np.hypot(*(plane - raw.plane)))
                if kind == raw.kind and pid not in taken and d <= best_d:
                    best, best_d = pid, d
            if best is not None:
                ids[i] = best
                taken.add(best)
        nxt = 0
        for i in range(len(raws)):
            if ids[i] is None:
                while nxt in taken:
                    nxt += 1
                ids[i] = nxt
                taken.add(nxt)
        self._previous = [(int(ids[i]), raws[i].kind, raws[i].plane) for i in range(len(raws))]
        return [int(i) for i in ids]


def generate_candidates(omap: ObstacleMap, agent_plane, heading: float, config: CandidateConfig | None = None,
                        candidate_set: str = DEFAULT_CANDIDATE_SET, ids: CandidateIds | None = None) -> list[Candidate]:
    """C_t for an agent at ``agent_plane`` (2,) facing ``heading`` (radians, plane = Habitat heading)."""
    cfg = config or CandidateConfig()
    generator = CANDIDATE_SETS.get(candidate_set)
    ctx = navigation_context(omap, agent_plane, heading, cfg.snap_radius)
    raws = generator(ctx, cfg)
    numbers = ids.assign(raws) if ids is not None else list(range(len(raws)))
    visited = omap.visited
    out = []
    for n, raw in zip(numbers, raws, strict=True):
        near_visited = bool(visited.size) and float(np.hypot(*(visited - raw.plane).T).min()) <= cfg.visited_radius
        out.append(Candidate(
            id=n, kind=raw.kind, cell=raw.cell, plane=np.asarray(raw.plane, dtype=float),
            position=plane_to_habitat(raw.plane, omap.habitat_height()), projected=raw.projected,
            size=raw.size, visited=near_visited,
        ))
    return out
