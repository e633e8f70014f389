import cv2
import numpy as np
import pytest

from evaltool.data.observation import CameraIntrinsics, Observation
from evaltool.data.pose import camera_pose_habitat, plane_to_habitat
from evaltool.errors import GeometryError
from evaltool.geometry.config import MapConfig
from evaltool.geometry.grid import GridFrame
from evaltool.geometry.obstacle_map import ObstacleMap
from tests.geometry.synthetic import CAMERA_HEIGHT, box_walls, depth_image, look_around, scan, walls_grid

K = CameraIntrinsics.from_hfov(90.0, 256, 256)


def test_inflation_of_one_obstacle_cell_has_radius_ceil_ra_over_rho():
    cfg = MapConfig(dilation_kernel=1, closing_kernel=1, agent_radius=0.1)  # 2 cells at 5 cm
    frame = GridFrame((0.0, 0.0), 0.05, (21, 21))
    hits = np.zeros(frame.shape, bool)
    hits[10, 10] = True
    m = ObstacleMap.from_grids(hits, np.ones(frame.shape, bool), frame, config=cfg)
    rr, cc = np.nonzero(m.inflated)
    dist = np.hypot(rr - 10, cc - 10)
    assert dist.max() == 2.0 and m.inflated.sum() == 13  # the radius-2 disk: 1 + 4 + 4 + 4
    assert m.obstacles.sum() == 1 and not m.navigable[rr, cc].any() and m.navigable.sum() == 21 * 21 - 13
    cfg3 = MapConfig(dilation_kernel=1, closing_kernel=1, agent_radius=0.11)  # ceil(2.2) = 3
    assert ObstacleMap.from_grids(hits, np.ones(frame.shape, bool), frame, config=cfg3).inflated.sum() == 29


def test_room_scan_marks_walls_free_floor_and_unknown_outside():
    walls = box_walls(-2.0, -2.0, 2.0, 2.0)
    m = ObstacleMap()
    stats = scan(m, walls, (0.0, 0.0), look_around())
    assert stats.pixels.valid == 256 * 256 and stats.free_carved
    truth = walls_grid(walls, m.frame)
    inner = np.zeros(m.frame.shape, bool)
    rr, cc = np.meshgrid(np.arange(m.frame.shape[0]), np.arange(m.frame.shape[1]), indexing="ij")
    p = m.frame.to_plane(np.stack([rr, cc], -1))
    inner = (np.abs(p[..., 0]) < 1.8) & (np.abs(p[..., 1]) < 1.8)
    outside = (np.abs(p[..., 0]) > 2.5) | (np.abs(p[..., 1]) > 2.5)
    assert m.free[inner].mean() == 1.0  # the whole room floor, carved by the rays
    assert m.unknown[outside].mean() == 1.0  # nothing behind the walls
    # the inner faces of the walls are obstacle cells
    face = truth & (np.abs(p[..., 0]) < 2.05) & (np.abs(p[..., 1]) < 2.05)
    assert m.obstacles[face].mean() > 0.95
    assert np.allclose(m.trajectory, [[0.0, 0.0]] * 4)


def test_nan_inf_zero_pixels_leave_the_map_as_without_them():
    walls = box_walls(-2.0, -2.0, 2.0, 2.0)
    T = camera_pose_habitat([0.0, CAMERA_HEIGHT, 0.0], 0.0)
    d = depth_image(walls, K, T)
    bad = d.copy()
    rng = np.random.default_rng(0)
    idx = rng.choice(d.size, 3000, replace=False)
    bad.ravel()[idx[:1000]] = np.nan
    bad.ravel()[idx[1000:2000]] = np.inf
    bad.ravel()[idx[2000:]] = 0.0
    clean, noisy = ObstacleMap(), ObstacleMap()
    clean.integrate(d, K, T, 0.0)
    stats = noisy.integrate(bad, K, T, 0.0)
    assert stats.pixels.non_finite == 2000 and stats.pixels.non_positive == 1000 and stats.pixels.valid == d.size - 3000
    assert clean.frame == noisy.frame
    # random missing pixels cost at most a few cells on the far wall, never add any
    assert not (noisy.obstacles & ~clean.obstacles).any()
    assert (clean.obstacles & ~noisy.obstacles).sum() <= 3
    assert (noisy.explored ^ clean.explored).sum() <= 10


def test_mismatched_depth_and_bad_pose_are_errors_and_leave_the_map_unchanged():
    m = ObstacleMap()
    T = camera_pose_habitat([0.0, CAMERA_HEIGHT, 0.0], 0.0)
    d = depth_image(box_walls(-2, -2, 2, 2), K, T)
    m.integrate(d, K, T, 0.0)
    before = (m.version, m.hits.copy(), m.explored_raw.copy())
    with pytest.raises(GeometryError, match="intrinsics"):
        m.integrate(d[:, :200], K, T, 0.0)
    skew = T.copy()
    skew[:3, :3] *= 1.02
    with pytest.raises(GeometryError, match="rotation"):
        m.integrate(d, K, skew, 0.0)
    assert m.version == before[0] and (m.hits == before[1]).all() and (m.explored_raw == before[2]).all()


def test_map_grows_and_keeps_earlier_cells_in_place():
    cfg = MapConfig(initial_size=4.0, grow_chunk=4.0)
    walls = box_walls(-2.0, -2.0, 2.0, 2.0) + box_walls(20.0, -2.0, 24.0, 2.0)
    m = ObstacleMap(cfg)
    scan(m, walls, (0.0, 0.0), look_around())
    first = m.frame
    hits_plane = first.to_plane(np.argwhere(m.hits))
    scan(m, walls, (22.0, 0.0), look_around())
    assert m.frame.shape[1] > first.shape[1] and m.frame.shape[1] * 0.05 >= 26.0
    # grown in whole chunks, origin moved by whole cells
    assert (m.frame.shape[1] - first.shape[1]) % 80 == 0
    shift = (np.array(first.origin) - np.array(m.frame.origin)) / 0.05
    assert np.allclose(shift, np.round(shift))
    assert m.hits[tuple(m.frame.to_cell(hits_plane).T)].all()
    assert m.free[tuple(m.frame.to_cell(np.array([[22.0, 0.0], [0.0, 0.0]])).T)].all()


def test_far_pose_beyond_max_size_is_refused():
    m = ObstacleMap(MapConfig(max_size=40.0))
    T = camera_pose_habitat([0.0, CAMERA_HEIGHT, 0.0], 0.0)
    d = depth_image(box_walls(-2, -2, 2, 2), K, T)
    m.integrate(d, K, T, 0.0)
    far = camera_pose_habitat([0.0, CAMERA_HEIGHT, -500.0], 0.0)
    with pytest.raises(GeometryError, match="max_size"):
        m.integrate(d, K, far, 0.0)


@pytest.mark.parametrize("x", [3e8, 1e17, 1e300])
def test_a_pose_too_far_out_for_float64_cells_is_refused_and_leaves_the_map_unchanged(x):
    # at 1e17 m the float64 spacing is 16 m: the grid used to collapse to one cell without a word
    depth = np.full((32, 32), 2.0, dtype=np.float32)
    K32 = CameraIntrinsics.from_hfov(90.0, 32, 32)
    m = ObstacleMap()
    with pytest.raises(GeometryError, match=r"from the origin, beyond 2.15e\+08 m \(2\*\*32 cells of 0.05 m\)"):
        m.integrate(depth, K32, camera_pose_habitat([x, 1.25, 0.0], 0.0), 0.0)
    assert m.frame is None and m.version == 0
    near = ObstacleMap()
    near.integrate(depth, K32, camera_pose_habitat([2e8, 1.25, 0.0], 0.0), 0.0)  # within reach: a real grid
    assert min(near.frame.shape) > 100 and near.obstacles.any()


def test_update_from_observation_uses_agent_floor_and_position():
    T = camera_pose_habitat(plane_to_habitat(np.array([0.5, 0.0]), 3.0 + CAMERA_HEIGHT), 0.0)
    walls = box_walls(-2, -2, 2, 2)
    T_floor0 = T.copy()
    T_floor0[1, 3] -= 3.0  # the synthetic layout stands on y = 0; the agent's floor is at y = 3
    d = depth_image(walls, K, T_floor0)
    obs = Observation(depth=d, intrinsics=K, T_world_camera=T, agent_position=plane_to_habitat(np.array([0.5, 0.0]), 3.0))
    m = ObstacleMap()
    stats = m.update(obs)
    assert m.floor_height == 3.0 and stats.obstacle_points > 0 and stats.below_floor_points == 0
    assert np.allclose(m.trajectory, [[0.5, 0.0]])
    with pytest.raises(GeometryError, match="floor_height"):
        ObstacleMap().update(Observation(depth=d, intrinsics=K, T_world_camera=T))


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2", "Auto", None])
def test_depth_stride_must_be_a_positive_integer(bad):
    from evaltool.errors import ConfigError

    with pytest.raises(ConfigError, match="depth_stride"):
        MapConfig(depth_stride=bad)


def test_auto_depth_stride_leaves_two_samples_per_cell_at_the_far_end_of_the_range():
    from evaltool.data.observation import CameraIntrinsics

    r2r, rxr = CameraIntrinsics.from_hfov(90.0, 256, 256), CameraIntrinsics.from_hfov(79.0, 640, 480)
    assert MapConfig().depth_stride == "auto"
    assert MapConfig(max_depth=10.0).stride_for(r2r) == 1  # 0.64 samples per cell at 10 m already
    assert MapConfig(max_depth=5.0).stride_for(rxr) == 2  # 3.9 samples per cell at 5 m: 1.9 at stride 2
    assert MapConfig(max_depth=5.0, resolution=0.1).stride_for(rxr) == 4
    assert MapConfig(max_depth=2.0).stride_for(r2r) == 2
    assert MapConfig(max_depth=5.0, depth_stride=1).stride_for(rxr) == 1
    assert MapConfig(max_depth=5.0, depth_stride=3).stride_for(r2r) == 3
    for cfg, intr in ((MapConfig(max_depth=5.0), rxr), (MapConfig(max_depth=10.0), r2r), (MapConfig(max_depth=2.0), r2r),
                      (MapConfig(max_depth=1.0, resolution=0.1), rxr)):
        k = cfg.stride_for(intr)
        per_cell = cfg.resolution * intr.fx / cfg.max_depth / k  # samples per cell across at max_depth
        assert 1.33 <= per_cell <= 4.0 or k == 1, (k, per_cell)


def test_depth_stride_two_uses_a_quarter_of_the_pixels_and_keeps_the_room():
    walls = box_walls(-2.0, -2.0, 2.0, 2.0)
    frame = GridFrame((-3.0, -3.0), 0.05, (120, 120))
    empty = np.zeros(frame.shape, bool)
    full = ObstacleMap.from_grids(empty, empty, frame)
    strided = ObstacleMap.from_grids(empty, empty, frame, config=MapConfig(depth_stride=2))
    s_full = scan(full, walls, (0.0, 0.0), look_around())
    s_half = scan(strided, walls, (0.0, 0.0), look_around())
    assert s_full.pixels.total == 256 * 256 and s_half.pixels.total == 128 * 128
    assert full.frame == strided.frame == frame
    for layer, at_least in (("obstacles", 0.95), ("free", 0.98)):
        a, b = getattr(full, layer), getattr(strided, layer)
        assert (a & b).sum() / (a | b).sum() > at_least, layer  # the same room at 5 cm


def test_windowed_layers_and_components_equal_a_whole_grid_recompute():
    walls = box_walls(-2.0, -2.0, 2.0, 2.0) + [(0.5, -0.3, 0.9, 0.3)]
    m = ObstacleMap()
    for k, th in enumerate(look_around(6)):
        scan(m, walls, (0.2 * k - 0.5, -0.1 * k), [th])
        whole = ObstacleMap.from_grids(m.hits.astype(bool), m.explored_raw.astype(bool), m.frame, m.floor_height)
        for layer in ("obstacles", "inflated", "explored", "free", "navigable", "unknown"):
            assert np.array_equal(getattr(m, layer), getattr(whole, layer)), (k, layer)
        comps = m.components()
        assert comps.version == m.version and m.components() is comps  # labelled once per version
        cell = np.argwhere(m.navigable)[0]
        labels = cv2.connectedComponents(m.navigable.astype(np.uint8), connectivity=8)[1]
        assert np.array_equal(comps.reachable_from(cell), labels == labels[tuple(cell)])
    empty = ObstacleMap.from_grids(np.zeros((5, 5), bool), np.zeros((5, 5), bool), GridFrame((0.0, 0.0), 0.05, (5, 5)))
    assert empty.components().label((2, 2)) == 0 and not empty.components().reachable_from((2, 2)).any()


def test_grid_cells_of_one_point_and_flat_indices_equal_the_general_path():
    rng = np.random.default_rng(7)
    frame = GridFrame((-3.1, -2.7), 0.05, (130, 117))
    pts = rng.uniform(-3.0, 2.5, size=(500, 2))
    pts[:10] = np.array(frame.origin) + np.arange(10)[:, None] * 0.05  # on cell borders
    cells = frame.to_cell(pts)
    assert [frame.to_cell(p).tolist() for p in pts] == cells.tolist()
    np.testing.assert_array_equal(frame.to_flat(pts), cells[:, 0] * frame.shape[1] + cells[:, 1])
    # a point no int64 holds or no floor has takes numpy's cast, as a batch does
    with np.errstate(invalid="ignore"):  # numpy's cast of nan / 1e300 warns, in both paths alike
        for bad in ([np.nan, 0.0], [1e300, 0.0]):
            np.testing.assert_array_equal(frame.to_cell(np.array(bad)), frame.to_cell(np.array([bad]))[0])


def test_cells_marked_by_flat_index_are_np_puts_on_c_and_fortran_ordered_grids():
    from evaltool.geometry.cell_window import mark_flat

    rng = np.random.default_rng(11)
    flat = rng.integers(0, 40 * 30, 300)
    for grid in (np.zeros((40, 30), np.uint8), np.asfortranarray(np.zeros((40, 30), np.uint8))):
        want = grid.copy(order="K")
        np.put(want, flat, 1)
        mark_flat(grid, flat)
        np.testing.assert_array_equal(grid, want)
        assert grid.sum() == len(set(flat.tolist()))
