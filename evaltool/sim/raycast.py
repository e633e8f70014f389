"""The open3d ray caster shared by the renderer and the navigable-map builder (open3d imported lazily)."""

from __future__ import annotations

import importlib
import sys
import types

import numpy as np

from evaltool.scenes.scene import Scene
from evaltool.sim.meshcheck import check_scene

#: open3d's plotly viewer: ``import open3d`` imports it, and with it dash, plotly and flask
PLOTLY_VIEWER = "open3d.visualization.draw_plotly"
#: the names ``open3d.visualization`` takes from it while open3d is imported
_VIEWER_NAMES = ("get_plotly_fig", "draw_plotly", "draw_plotly_server")


class _DeferredViewer(types.ModuleType):
    """Stands in for :data:`PLOTLY_VIEWER` while open3d is imported: its functions, and any other name
    of the module, import the real module the first time they are used."""

    def __init__(self):
        super().__init__(PLOTLY_VIEWER, "open3d's plotly viewer, imported on first use (evaltool.sim.raycast)")
        for name in _VIEWER_NAMES:
            setattr(self, name, self._forward(name))

    def _real(self) -> types.ModuleType:
        if sys.modules.get(PLOTLY_VIEWER) is self:
            del sys.modules[PLOTLY_VIEWER]
        return importlib.import_module(PLOTLY_VIEWER)

    def _forward(self, name: str):
        def call(*args, **kwargs):
            return getattr(self._real(), name)(*args, **kwargs)

        call.__name__ = call.__qualname__ = name
        return call

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._real(), name)


def import_open3d() -> types.ModuleType:
    """``import open3d`` without importing its plotly viewer until someone uses it.

    open3d's ``__init__`` imports ``open3d.visualization``, whose ``draw_plotly`` module imports dash,
    plotly and flask: 0.3-0.4 s of open3d's 0.9-1.0 s import here, paid by every process that
    renders (each run, each pool worker). evaltool never draws with plotly, so that one module is
    registered first as a stand-in whose names import the real one when used:
    ``open3d.visualization.draw_plotly(...)`` still works. An open3d imported before is returned as it is.
    """
    if "open3d" not in sys.modules and PLOTLY_VIEWER not in sys.modules:
        sys.modules[PLOTLY_VIEWER] = _DeferredViewer()
    import open3d

    return open3d


class RayCaster:
    """All triangles of a scene in one open3d ``RaycastingScene`` (geometry 0; primitive id = face index);
    ``threads``: the ``nthreads`` of every ``cast_rays`` call (0: open3d's default, every core; the
    frames are the same either way, ``speed.cast_threads`` in :mod:`evaltool.runs.speed`)."""

    def __init__(self, scene: Scene, threads: int = 0):
        o3d = import_open3d()
        check_scene(scene)
        self._o3d = o3d
        self.threads = int(threads)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(scene.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(scene.faces, dtype=np.uint32)),
        )

    def rays_pinhole(self, K: np.ndarray, T_world_camera: np.ndarray, width: int, height: int):
        """(H, W, 6) open3d rays of a pinhole camera; direction camera-z is 1, so t_hit is planar depth."""
        extrinsic = np.linalg.inv(np.asarray(T_world_camera, dtype=np.float64))
        return self.scene.create_rays_pinhole(
            self._o3d.core.Tensor(np.asarray(K, dtype=np.float64)), self._o3d.core.Tensor(extrinsic), int(width), int(height)
        )

    def tensor(self, array: np.ndarray):
        """An open3d tensor sharing ``array``'s memory (float32, C-contiguous)."""
        return self._o3d.core.Tensor.from_numpy(array)

    def cast(self, rays) -> dict:
        """``cast_rays`` on open3d rays, or on a (..., 6) float32 numpy array; returns the open3d dict."""
        if isinstance(rays, np.ndarray):
            rays = self._o3d.core.Tensor(np.ascontiguousarray(rays, dtype=np.float32))
        return self.scene.cast_rays(rays, nthreads=self.threads)

    def hit_distance(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(N,) ray parameter of the first hit (inf on a miss) for numpy origins/directions (N, 3)."""
        rays = np.concatenate([origins, np.broadcast_to(directions, origins.shape)], axis=1).astype(np.float32)
        return self.cast(rays)["t_hit"].numpy()

    def hit_with_normals(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Like :meth:`hit_distance`, also returning the (N, 3) normals of the hit triangles."""
        rays = np.concatenate([origins, np.broadcast_to(directions, origins.shape)], axis=1).astype(np.float32)
        ans = self.cast(rays)
        return ans["t_hit"].numpy(), ans["primitive_normals"].numpy()
