"""Synthetic real-format scans written by the tests: a 6 x 4 m z-up room with a few boxes.

MP3D: ``<scan>_semantic.ply`` (binary, habitat's datatool layout: vertex x y z float + rgb uchar,
face ``vertex_indices`` + int ``object_id``, or the id per vertex) and ``<scan>.house`` (ASCII 1.1).
HM3D: ``<id>.semantic.glb`` (vertex colours) and ``<id>.semantic.txt``. Coordinates are written
z-up, as the real files are; :data:`EXPECTED` holds what the loaders must give in Habitat's frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

ROOM = (6.0, 4.0, 2.5)
#: (object index, region, raw category, mpcat40, centre z-up, extents (box frame), yaw about z in deg)
OBJECTS = [
    (0, 0, "wall", "wall", None, None, 0.0),
    (1, 0, "floor", "floor", None, None, 0.0),
    (2, 0, "sofa", "sofa", (1.2, 3.3, 0.4), (1.8, 0.8, 0.8), 0.0),
    (3, 1, "bed", "bed", (4.6, 2.9, 0.3), (1.9, 1.3, 0.6), 30.0),
    (4, 0, "kitchen#counter", "counter", (3.0, 0.35, 0.45), (1.2, 0.5, 0.9), 0.0),
    (5, 1, "night#stand", "chest_of_drawers", (5.6, 1.8, 0.3), (0.4, 0.4, 0.6), 0.0),
]
#: region index, label code, z-up box (lo, hi)
REGIONS = [(0, "l", (0.0, 0.0, 0.0), (3.2, 4.0, 2.5)), (1, "b", (3.2, 0.0, 0.0), (6.0, 4.0, 2.5))]
#: Habitat-frame start and goal of the test episode (plane: on the floor, clear of the boxes)
START = (0.6, 0.0, -1.6)
GOAL = (5.3, 0.0, -1.0)


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _z_up_to_habitat(p) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def meshes_z_up() -> list[tuple[int, trimesh.Trimesh]]:
    """(object index, mesh) in the z-up file frame: floor, four walls, the furniture boxes."""
    w, d, h = ROOM
    out = []
    floor = trimesh.Trimesh(vertices=[[0, 0, 0], [w, 0, 0], [w, d, 0], [0, d, 0]], faces=[[0, 1, 2], [0, 2, 3]],
                            process=False)
    out.append((1, floor))
    t = 0.1
    for ext, ctr in (((w, t, h), (w / 2, -t / 2, h / 2)), ((w, t, h), (w / 2, d + t / 2, h / 2)),
                     ((t, d, h), (-t / 2, d / 2, h / 2)), ((t, d, h), (w + t / 2, d / 2, h / 2))):
        tf = np.eye(4)
        tf[:3, 3] = ctr
        out.append((0, trimesh.creation.box(extents=ext, transform=tf)))
    for idx, _, _, _, ctr, ext, yaw in OBJECTS:
        if ctr is None:
            continue
        tf = np.eye(4)
        tf[:3, :3] = _rot_z(yaw)
        tf[:3, 3] = ctr
        out.append((idx, trimesh.creation.box(extents=ext, transform=tf)))
    return out


def _color(idx: int) -> tuple[int, int, int]:
    return (40 + 30 * idx, 200 - 25 * idx, 90 + 11 * idx)


def write_semantic_ply(path: Path, *, per_vertex: bool = False) -> Path:
    parts = meshes_z_up()
    verts = np.concatenate([m.vertices for _, m in parts])
    offsets = np.cumsum([0] + [len(m.vertices) for _, m in parts])[:-1]
    faces = np.concatenate([m.faces + o for (_, m), o in zip(parts, offsets, strict=True)])
    face_ids = np.concatenate([np.full(len(m.faces), i) for i, m in parts])
    vert_ids = np.concatenate([np.full(len(m.vertices), i) for i, m in parts])
    rgb = np.array([_color(i) for i in vert_ids], dtype=np.uint8)
    vprops = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if per_vertex:
        vprops.append(("object_id", "<i4"))
    v = np.zeros(len(verts), dtype=vprops)
    v["x"], v["y"], v["z"] = verts.T
    v["red"], v["green"], v["blue"] = rgb.T
    fprops = [("n", "u1"), ("i", "<i4", (3,))] + ([] if per_vertex else [("object_id", "<i4")])
    f = np.zeros(len(faces), dtype=fprops)
    f["n"], f["i"] = 3, faces
    if per_vertex:
        v["object_id"] = vert_ids
    else:
        f["object_id"] = face_ids
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(verts)}",
              "property float x", "property float y", "property float z",
              "property uchar red", "property uchar green", "property uchar blue"]
    if per_vertex:
        header.append("property int object_id")
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    if not per_vertex:
        header.append("property int object_id")
    header.append("end_header")
    path.write_bytes(("\n".join(header) + "\n").encode() + v.tobytes() + f.tobytes())
    return path


def house_text(name: str) -> str:
    w, d, h = ROOM
    z5 = "0 0 0 0 0"
    lines = ["ASCII 1.1",
             f"H {name} house 0 0 0 0 0 {len(OBJECTS)} {len(OBJECTS)} {len(REGIONS)} 0 1  {z5}  0 0 0 {w} {d} {h}  {z5}",
             f"L 0 {len(REGIONS)} - {w / 2} {d / 2} 0  0 0 0 {w} {d} {h}  {z5}"]
    for idx, code, lo, hi in REGIONS:
        c = [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
        lines.append(f"R {idx} 0 0 0 {code}  {c[0]} {c[1]} 0  {' '.join(map(str, lo))} {' '.join(map(str, hi))}  {z5}")
    for idx, _, raw, mpcat, *_ in OBJECTS:
        lines.append(f"C {idx} {idx + 1} {raw} {idx + 1} {mpcat} {z5}")
    for idx, region, _, _, ctr, ext, yaw in OBJECTS:
        if ctr is None:  # walls / floor: a box of the room
            ctr, ext, yaw = (w / 2, d / 2, h / 2), (w, d, h), 0.0
        r = _rot_z(yaw)
        a0, a1 = r[:, 0], r[:, 1]
        vals = [*ctr, *a0, *a1, *(e / 2 for e in ext)]
        lines.append(f"O {idx} {region} {idx} " + " ".join(f"{x:.6f}" for x in vals) + " 0 0 0 0 0 0 0 0")
    lines.append("E 0 2 2 1.0 1.2 3.3 0.4 0.3 2.9 0 2.1 3.7 0.8 0 0 0 0 0")
    return "\n".join(lines) + "\n"


def write_mp3d_scan(root: Path, scan: str = "synthScan01", *, per_vertex: bool = False, glb: bool = True) -> Path:
    """``root/<scan>/{<scan>_semantic.ply, <scan>.house[, <scan>.glb]}``; returns the scan folder."""
    d = root / scan
    d.mkdir(parents=True, exist_ok=True)
    write_semantic_ply(d / f"{scan}_semantic.ply", per_vertex=per_vertex)
    (d / f"{scan}.house").write_text(house_text(scan))
    if glb:  # the textured mesh habitat renders: same geometry, no labels (we read the semantic PLY)
        trimesh.util.concatenate([m for _, m in meshes_z_up()]).export(d / f"{scan}.glb")
    return d


HM3D_CATEGORIES = {0: "wall", 1: "floor", 2: "couch", 3: "bed", 4: "kitchen counter", 5: "nightstand"}


def write_hm3d_scan(root: Path, scan_id: str = "AbCdEfGhIjK", *, folder: str = "00800-AbCdEfGhIjK") -> Path:
    """``root/<folder>/{<id>.semantic.glb, <id>.semantic.txt}`` (HM3D instance id = index + 1)."""
    d = root / folder
    d.mkdir(parents=True, exist_ok=True)
    scene = trimesh.Scene()
    for k, (idx, mesh) in enumerate(meshes_z_up()):
        m = mesh.copy()
        m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.tile([*_color(idx), 255], (len(m.vertices), 1)))
        scene.add_geometry(m, geom_name=f"part{k}")
    scene.export(d / f"{scan_id}.semantic.glb")
    lines = ["HM3D Semantic Annotations"]
    for idx, name in HM3D_CATEGORIES.items():
        r, g, b = _color(idx)
        lines.append(f'{idx + 1},{r:02X}{g:02X}{b:02X},"{name}",{0 if idx in (2, 4) else 1}')
    (d / f"{scan_id}.semantic.txt").write_text("\n".join(lines) + "\n")
    return d


def expected_center(idx: int) -> np.ndarray:
    """Habitat-frame centre of object ``idx``."""
    ctr = next(o[4] for o in OBJECTS if o[0] == idx)
    return _z_up_to_habitat(ctr)


def write_r2r_ce_split(root: Path, episodes: list[dict], split: str = "val_unseen") -> Path:
    """``root/<split>/<split>.json.gz`` + ``<split>_gt.json.gz`` in R2R-CE's format (episode ids ints in
    the episode file, str keys in the gt file; gt locations = the reference path here)."""
    import gzip
    import json

    d = root / split
    d.mkdir(parents=True, exist_ok=True)
    with gzip.open(d / f"{split}.json.gz", "wt") as fh:
        json.dump({"episodes": episodes, "instruction_vocab": {"word_list": []}}, fh)
    gt = {str(e["episode_id"]): {"locations": e["reference_path"], "actions": [1] * (len(e["reference_path"]) - 1) + [0],
                                 "forward_steps": len(e["reference_path"]) - 1} for e in episodes}
    with gzip.open(d / f"{split}_gt.json.gz", "wt") as fh:
        json.dump(gt, fh)
    return root


def r2r_ce_episode(episode_id: int, scan: str, start=START, goal=GOAL, text: str | None = None) -> dict:
    """One R2R-CE-format episode record (y-up Habitat coordinates)."""
    start, goal = [float(v) for v in start], [float(v) for v in goal]
    mid = [(a + b) / 2 for a, b in zip(start, goal, strict=True)]
    return {
        "episode_id": episode_id, "trajectory_id": 4000 + episode_id, "scene_id": f"mp3d/{scan}/{scan}.glb",
        "start_position": start, "start_rotation": [0.0, 0.7071068, 0.0, 0.7071068],
        "info": {"geodesic_distance": float(np.linalg.norm(np.subtract(goal, start)))},
        "goals": [{"position": goal, "radius": 3.0}],
        "instruction": {"instruction_text": text or "Walk past the sofa and the kitchen counter and stop by the nightstand.",
                        "instruction_tokens": [5, 6, 7]},
        "reference_path": [start, mid, goal],
    }
