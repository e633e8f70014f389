"""Per-scene cache on disk: the loaded scene, navigable maps per floor, geodesic fields per goal.

A closed-loop run used to pay, per scene and per process, for importing trimesh and parsing the
mesh file, for ray casting the navigable map and for one Dijkstra per goal. :class:`SceneCache`
builds each of these once (on first use) and stores it under ``<datasets root>/.scene_cache/``:

- ``<scene key>.scene.pkl``: the :class:`~evaltool.scenes.scene.Scene` (numpy arrays and plain
  records; read back with an unpickler that admits only numpy, builtins and evaltool's scene
  record, so a stray file cannot run code);
- ``<scene key>.floor-<floor key>.npz``: every navigable component of one floor level for one agent
  body (:func:`~evaltool.sim.navigable.compute_floor_map`); the start's component is taken from it
  exactly as :func:`~evaltool.sim.navigable.compute_navigable_map` does;
- ``<scene key>.floor-<floor key>.fields/<component>-<row>_<col>.npz``: the distance field and
  predecessors of one goal cell on one component (:func:`evaltool.sim.geodesic._solve`'s result),
  and ``<component>-nearest.npz``, the component's nearest-navigable-cell index (what
  :meth:`~evaltool.sim.navigable.NavigableMap.nearest_cells` computes with scipy.ndimage).

The scene key digests the mesh file's path, size and modification time (and its sidecar's),
:data:`evaltool.sim.SIM_VERSION`, :data:`CACHE_FORMAT` and the source of the modules whose code
decides these values (scene loading, navigable map, geodesic), so a changed file or simulator
rebuilds them. Files are written to a temporary name and renamed, so parallel workers may share
a cache. Everything read back equals what the direct computation gives (same arrays, same floats).
"""

from __future__ import annotations

import hashlib
import io
import pickle
import re
import zipfile
from dataclasses import astuple
from functools import lru_cache
from pathlib import Path

import numpy as np

from evaltool.geometry.grid import GridFrame
from evaltool.io.files import write_atomic
from evaltool.scenes.loaders import LoadConfig
from evaltool.scenes.resolve import open_scene, resolve_scene_path
from evaltool.scenes.scene import Scene
from evaltool.scenes.sidecar import find_sidecar
from evaltool.sim import SIM_VERSION, geodesic
from evaltool.sim.meshcheck import scene_label
from evaltool.sim.navigable import (
    NavigableConfig,
    NavigableMap,
    compute_floor_map,
    floor_of,
    select_component,
)

#: layout of the cache files; bump when it changes
CACHE_FORMAT = 1
CACHE_DIR = ".scene_cache"
_PACKAGE = Path(__file__).resolve().parents[1]
#: modules whose code decides what the cache holds (their source is part of every key)
KEY_SOURCES = ("scenes/*.py", "sim/navigable.py", "sim/geodesic.py", "sim/meshcheck.py", "sim/scene_cache.py",
               "geometry/grid.py", "data/pose.py")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """Digest of :data:`SIM_VERSION`, :data:`CACHE_FORMAT` and the source of :data:`KEY_SOURCES`."""
    h = hashlib.blake2b(f"sim{SIM_VERSION}:fmt{CACHE_FORMAT}".encode(), digest_size=16)
    for pattern in KEY_SOURCES:
        for path in sorted(_PACKAGE.glob(pattern)):
            h.update(path.relative_to(_PACKAGE).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _file_stamp(path: Path | None) -> str:
    if path is None:
        return "-"
    st = path.stat()
    return f"{path.resolve()}:{st.st_size}:{st.st_mtime_ns}"


def scene_key(scene_id: str, mesh: Path) -> str:
    """The cache key of a scene loaded from ``mesh`` (see the module doc)."""
    h = hashlib.blake2b(digest_size=16)
    for part in (code_digest(), scene_id, _file_stamp(mesh), _file_stamp(find_sidecar(mesh)), repr(LoadConfig())):
        h.update(part.encode())
        h.update(b"\0")
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", scene_id).strip("_")[-60:]
    return f"{safe}-{h.hexdigest()}"


class _SceneUnpickler(pickle.Unpickler):
    """Admits only what a pickled Scene holds."""

    ALLOWED_PREFIXES = ("numpy", "evaltool.scenes.scene")
    ALLOWED_BUILTINS = {"dict", "list", "tuple", "set", "frozenset", "str", "int", "float", "bool", "complex", "bytes"}

    def find_class(self, module: str, name: str):
        if module == "builtins" and name in self.ALLOWED_BUILTINS:
            return super().find_class(module, name)
        if module.split(".")[0] == "numpy" or module == "evaltool.scenes.scene":
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"scene cache: {module}.{name} is not allowed")


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, data)


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _read_npz(path: Path) -> dict | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):  # missing or truncated: rebuild it
        return None


def _floor_key(floor: float, config: NavigableConfig) -> str:
    h = hashlib.blake2b(repr((float(floor).hex(), astuple(config))).encode(), digest_size=8)
    return h.hexdigest()


class SceneCache:
    """Scenes, navigable maps and geodesic fields of one scenes root, from disk when cached.

    Args:
        root: the scenes root (``datasets/build``); the cache lives in ``root/.scene_cache``.
        cache_dir: another cache folder; ``None``: the default.
        enabled: ``False`` computes everything directly and writes nothing.
    """

    def __init__(self, root: str | Path, cache_dir: str | Path | None = None, enabled: bool = True):
        self.root = Path(root)
        self.dir = Path(cache_dir) if cache_dir is not None else self.root / CACHE_DIR
        self.enabled = bool(enabled)
        self.hits: dict[str, int] = {"scene": 0, "floor": 0, "field": 0}
        self.misses: dict[str, int] = {"scene": 0, "floor": 0, "field": 0}
        self._keys: dict[str, str] = {}

    # --- scene --------------------------------------------------------------------------------
    def _key(self, scene_id: str) -> str:
        key = self._keys.get(scene_id)
        if key is None:
            key = self._keys[scene_id] = scene_key(scene_id, resolve_scene_path(scene_id, self.root))
        return key

    def scene(self, scene_id: str) -> Scene:
        """The scene ``scene_id`` under the root (:func:`~evaltool.scenes.resolve.open_scene`)."""
        if not self.enabled:
            return open_scene(scene_id, self.root)
        path = self.dir / f"{self._key(scene_id)}.scene.pkl"
        if path.is_file():
            try:
                with open(path, "rb") as f:
                    scene = _SceneUnpickler(f).load()
                if isinstance(scene, Scene) and scene.scene_id == scene_id:
                    self.hits["scene"] += 1
                    return scene
            except (OSError, EOFError, pickle.UnpicklingError, AttributeError, TypeError, ValueError):
                pass  # unreadable: rebuilt below
        scene = open_scene(scene_id, self.root)
        self.misses["scene"] += 1
        _write_atomic(path, pickle.dumps(scene, protocol=5))
        return scene

    # --- navigable map ------------------------------------------------------------------------
    def navigable_map(self, scene: Scene, start, agent_radius: float, agent_height: float, *, caster=None) -> NavigableMap:
        """:func:`~evaltool.sim.navigable.compute_navigable_map` of ``scene`` for ``start`` (the
        start's component of its floor), with the floor's map from the cache."""
        config = NavigableConfig(agent_radius=agent_radius, agent_height=agent_height)
        floor = floor_of(scene, start, config)
        base = None
        path = self._floor_path(scene.scene_id, floor, config) if self.enabled else None
        if path is not None and path.is_file():
            z = _read_npz(path)
            if z is not None and {"grid", "origin", "resolution", "floor"} <= z.keys():
                frame = GridFrame(origin=(float(z["origin"][0]), float(z["origin"][1])),
                                  resolution=float(z["resolution"]), shape=tuple(int(v) for v in z["grid"].shape))
                grid = z["grid"]
                base = NavigableMap(grid, frame, float(z["floor"]), scene.scene_id, config, grid)
                self.hits["floor"] += 1
        if base is None:
            base = compute_floor_map(scene, floor, config, caster=caster)
            if path is not None:
                self.misses["floor"] += 1
                f = base.frame
                _write_atomic(path, _npz_bytes(grid=base.grid, origin=np.array(f.origin), resolution=np.array(f.resolution),
                                               floor=np.array(base.floor_height)))
        navmap = select_component(base, start, where=scene_label(scene))
        if path is not None:
            navmap._cache["scene_cache"] = (path, self)
        return navmap

    def _floor_path(self, scene_id: str, floor: float, config: NavigableConfig) -> Path:
        return self.dir / f"{self._key(scene_id)}.floor-{_floor_key(floor, config)}.npz"

    # --- geodesic fields ----------------------------------------------------------------------
    def prepare_goals(self, navmap: NavigableMap, goals) -> None:
        """Put the distance field of every goal (Habitat points) into ``navmap``'s field cache: read
        from disk, or solved (Dijkstra) and written. A map not made by this cache is left alone."""
        tag = navmap._cache.get("scene_cache")
        if tag is None:
            return
        floor_path = tag[0]
        comp = self._component_id(navmap)
        if "nearest" not in navmap._cache:  # NavigableMap.nearest_cells' index (scipy.ndimage's EDT)
            path = floor_path.with_suffix(".fields") / f"{comp}-nearest.npz"
            z = _read_npz(path) if path.is_file() else None
            if z is not None and "index" in z and z["index"].shape == (2, *navmap.grid.shape):
                navmap._cache["nearest"] = z["index"]
            else:
                navmap.nearest_cells(np.zeros(3))
                _write_atomic(path, _npz_bytes(index=navmap._cache["nearest"]))
        fields = navmap._cache.setdefault("fields", geodesic.OrderedDict())
        for goal in goals:
            cell = geodesic._goal_cell(navmap, goal)
            if cell in fields:
                continue
            path = floor_path.with_suffix(".fields") / f"{comp}-{cell[0]}_{cell[1]}.npz"
            z = _read_npz(path) if path.is_file() else None
            if z is not None and {"field", "pred"} <= z.keys() and z["field"].shape == navmap.grid.shape:
                fields[cell] = (z["field"], z["pred"])
                self.hits["field"] += 1
                continue
            field, pred = geodesic._solve(navmap, cell)
            self.misses["field"] += 1
            _write_atomic(path, _npz_bytes(field=field, pred=pred))

    @staticmethod
    def _component_id(navmap: NavigableMap) -> str:
        """The component's first navigable cell (row-major): names it within its floor's map."""
        first = int(np.flatnonzero(navmap.grid.ravel())[0])
        return str(first)
