"""M_G built from rendered depth of a generated apartment vs. the simulator's true navigable map.

Viewpoints: navigable cells on a 1.5 m lattice, 8 headings each (an oracle exploration, not an agent
trajectory), rendered by the simulator's ray caster with the R2R-CE depth camera. Measured on
seeds 0 and 1 with the default MapConfig: IoU 0.895 and 0.911; cells we call navigable that are
not: 4 and 0 of ~14k / 17k. The ellipse dilation costs one cell along every wall: without it seed 0
gives IoU 0.963, but 233 cells (1.7 %) leak through sparsely sampled wall faces.
"""

import numpy as np
import pytest

from evaltool.data.pose import camera_pose_habitat, plane_to_habitat
from evaltool.geometry.candidates import navigation_context
from evaltool.geometry.config import MapConfig
from evaltool.geometry.obstacle_map import ObstacleMap

pytest.importorskip("evaltool.sim.navigable", reason="the simulator (evaltool.sim) is not in this tree")
pytest.importorskip("open3d", reason="open3d renders the scene")


def explored_iou(seed: int, config: MapConfig, lattice: int = 30):
    from evaltool.scenes.generator.apartment import generate_scene
    from evaltool.sim.navigable import compute_navigable_map
    from evaltool.sim.presets import get_preset
    from evaltool.sim.render import Renderer

    scene = generate_scene(seed)
    pre = get_preset("r2r")
    nav = compute_navigable_map(scene, pre.agent_radius, pre.agent_height, config.resolution)
    K = pre.depth_intrinsics
    renderer = Renderer(scene)
    rr, cc = np.nonzero(nav.grid)
    sel = (rr % lattice == 0) & (cc % lattice == 0)
    views = nav.frame.to_plane(np.stack([rr[sel], cc[sel]], axis=1))
    m = ObstacleMap(config)
    for p in views:
        pos = plane_to_habitat(p, nav.floor_height) + np.array([0.0, pre.camera_height, 0.0])
        for k in range(8):
            T = camera_pose_habitat(pos, 2 * np.pi * k / 8)
            depth, _, _ = renderer.render(K, T, pre.min_depth, pre.max_depth, with_rgb=False)
            m.integrate(depth, K, T, nav.floor_height, p)
    reach = navigation_context(m, views[0], 0.0, 0.5).reachable
    R, C = np.meshgrid(np.arange(nav.frame.shape[0]), np.arange(nav.frame.shape[1]), indexing="ij")
    cells = m.frame.to_cell(nav.frame.to_plane(np.stack([R, C], axis=-1)))
    inside = m.frame.contains(cells)
    ours = np.zeros(nav.frame.shape, bool)
    ours[inside] = reach[cells[inside][:, 0], cells[inside][:, 1]]
    truth = nav.grid
    return (ours & truth).sum() / (ours | truth).sum(), int((ours & ~truth).sum()), int(truth.sum())


@pytest.mark.parametrize("seed, expected", [(0, 0.895), pytest.param(1, 0.911, marks=pytest.mark.slow)])
def test_map_from_rendered_depth_matches_the_true_navigable_map(seed, expected):
    iou, false_navigable, truth_cells = explored_iou(seed, MapConfig())
    assert iou == pytest.approx(expected, abs=0.03)
    assert false_navigable <= 0.002 * truth_cells  # never claims space the agent cannot occupy


@pytest.mark.slow
def test_without_the_wall_dilation_the_map_is_closer_but_leaks():
    iou, false_navigable, truth_cells = explored_iou(0, MapConfig(dilation_kernel=1))
    assert iou == pytest.approx(0.963, abs=0.02)
    assert false_navigable > 0.005 * truth_cells


def test_follower_config_from_the_simulator_presets():
    from evaltool.geometry.config import FollowerConfig
    from evaltool.sim.presets import get_preset

    assert FollowerConfig.from_preset(get_preset("r2r")).turn_angle_deg == 15.0
    assert FollowerConfig.from_preset(get_preset("rxr")).turn_angle_deg == 30.0
