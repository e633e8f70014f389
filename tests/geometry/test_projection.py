import math

import numpy as np
import pytest

from evaltool.data.observation import CameraIntrinsics
from evaltool.data.pose import camera_pose_habitat, heading_to_quaternion
from evaltool.errors import GeometryError
from evaltool.geometry.free_space import free_space_polygon
from evaltool.geometry.projection import (
    backproject,
    check_depth,
    check_pose,
    pose_matrix,
    quaternion_to_matrix,
)

K = CameraIntrinsics.from_hfov(90.0, 4, 4)


def test_depth_size_must_match_intrinsics():
    with pytest.raises(GeometryError, match="4x4"):
        check_depth(np.ones((3, 4)), K)
    with pytest.raises(GeometryError, match="2-D"):
        check_depth(np.ones(16), K)
    assert check_depth(np.ones((4, 4, 1)), K).shape == (4, 4)


def test_invalid_pixels_are_counted_and_never_projected():
    d = np.full((4, 4), 2.0, dtype=np.float32)
    d[0, 0], d[0, 1], d[0, 2], d[0, 3] = np.nan, np.inf, 0.0, -1.0
    d[1, 0] = 0.01  # nearer than min_depth
    d[1, 1] = 10.0  # no return at max_depth
    pts, counts = backproject(d, K, np.eye(4), 0.05, 10.0)
    assert (counts.non_finite, counts.non_positive, counts.too_near, counts.no_return) == (2, 2, 1, 1)
    assert counts.valid == 10 and counts.ignored == 6 and pts.shape == (10, 3)
    assert np.all(np.isfinite(pts)) and np.allclose(pts[:, 2], 2.0)


def test_backprojection_of_a_pixel_is_analytic():
    # 90 deg HFOV, 4 px: fx = 2; pixel (u=3, v=1) centre is at x = (3.5 - 2) / 2 = 0.75, y = -0.25
    d = np.zeros((4, 4), dtype=np.float32)
    d[1, 3] = 2.0
    T = camera_pose_habitat([1.0, 1.5, 0.0], 0.0)  # looking along -Z, image right = +X
    pts, _ = backproject(d, K, T, 0.05, 10.0)
    assert np.allclose(pts, [[1.0 + 1.5, 1.5 + 0.5, -2.0]])


def test_pose_checks():
    T = camera_pose_habitat([0, 1, 0], 0.3)
    assert np.allclose(check_pose(T), T)
    bad = T.copy()
    bad[:3, :3] *= 1.1  # scaled rotation (a non-unit quaternion turned into a matrix)
    with pytest.raises(GeometryError, match="not a rotation"):
        check_pose(bad)
    nan = T.copy()
    nan[0, 3] = np.nan
    with pytest.raises(GeometryError, match="NaN"):
        check_pose(nan)
    with pytest.raises(GeometryError, match="4x4"):
        check_pose(np.eye(3))


def test_quaternions_renormalised_within_tolerance_else_refused():
    q = np.array(heading_to_quaternion(0.7))
    R = quaternion_to_matrix(q * 1.001)
    assert np.allclose(R, quaternion_to_matrix(q)) and np.allclose(R.T @ R, np.eye(3))
    assert np.isclose(math.atan2(R[0, 2], R[0, 0]), 0.7)  # rotation about +Y by 0.7
    with pytest.raises(GeometryError, match="norm 2"):
        pose_matrix([0, 0, 0], q * 2.0)
    with pytest.raises(GeometryError, match="norm"):
        quaternion_to_matrix([0, 0, 0, 0])


def test_free_polygon_stops_at_obstacles_and_reaches_far_floor():
    # two points straight ahead: floor at 3 m, obstacle at 2 m -> the bin carves to 2 m
    pts = np.array([[3.0, 0.0], [2.0, 0.0], [0.0, 4.0]])
    poly = free_space_polygon([0, 0], [1, 0], pts, np.array([False, True, False]), np.array([True, False, True]),
                              np.deg2rad(1.0))
    r = np.hypot(*poly.T)
    assert np.isclose(r.max(), 4.0)  # the floor point to the left
    ahead = poly[np.abs(np.arctan2(poly[:, 1], poly[:, 0])) < np.deg2rad(1.01)]
    assert np.isclose(np.hypot(*ahead.T).max(), 2.0)
    assert free_space_polygon([0, 0], [1, 0], pts[:0], np.zeros(0, bool), np.zeros(0, bool), 0.01) is None



def test_classify_depth_of_a_frame_without_its_top_rows_is_backproject_and_the_height_test():
    # a sparse frame leaves its top rows out (0) and every pixel below valid: the points come from that
    # block without gathers, and must be backproject's, bit for bit and in order
    from evaltool.data.pose import habitat_to_plane
    from evaltool.geometry.depth_points import classify_depth

    intr = CameraIntrinsics.from_hfov(90.0, 64, 48)
    depth = np.random.default_rng(3).uniform(0.3, 4.0, size=(48, 64)).astype(np.float32)
    T = camera_pose_habitat([0.4, 1.5, -0.2], 0.6)
    for top in (0, 7, 24, 48):
        d = depth.copy()
        d[:top] = 0.0
        got = classify_depth(d, intr, T, 0.05, 10.0, 0.0, 0.15, 1.5)
        pts, counts = backproject(d, intr, T, 0.05, 10.0)
        h = pts[:, 1]
        np.testing.assert_array_equal(got.obstacles, habitat_to_plane(pts[(h > 0.15) & (h < 1.5)]).reshape(-1, 2))
        np.testing.assert_array_equal(got.floor, habitat_to_plane(pts[np.abs(h) <= 0.15]).reshape(-1, 2))
        assert got.counts == counts and counts.non_positive == top * 64


@pytest.mark.parametrize("position", [[0.4, 1.5, -0.2], [0.0, 1.5, 0.0], [0.0, 0.0, 0.0], [3.0, 0.0, -7.5]])
@pytest.mark.parametrize("heading, pitch", [(0.6, 0.0), (0.0, 0.0), (math.pi / 2, 0.0), (math.pi, 0.0), (0.3, -0.5),
                                            (None, None)])
def test_classify_depth_leaves_out_zero_terms_without_changing_a_bit(position, heading, pitch):
    # a level camera's zero rotation entries give signed-zero terms, left out where the translation is
    # nonzero; translations with zero components and axis-aligned headings take the other path: both
    # must be backproject's points, bit for bit (odd width: a column looks straight ahead)
    from evaltool.data.pose import habitat_to_plane
    from evaltool.geometry.depth_points import classify_depth

    intr = CameraIntrinsics.from_hfov(90.0, 65, 47)
    depth = np.random.default_rng(5).uniform(0.3, 4.0, size=(47, 65)).astype(np.float32)
    if heading is None:  # negative zeros everywhere: leaving out a zero term would flip signs of zero
        z = -0.0
        T = np.array([[-1.0, z, z, z], [z, -1.0, z, position[1]], [z, z, 1.0, z], [0.0, 0.0, 0.0, 1.0]])
    else:
        T = camera_pose_habitat(position, heading, pitch)
    floor = float(position[1]) - 1.25
    got = classify_depth(depth, intr, T, 0.05, 10.0, floor, 0.15, 1.5)
    pts, _ = backproject(depth, intr, T, 0.05, 10.0)
    h = pts[:, 1] - floor

    def bits(a):  # the bit patterns (assert_array_equal takes -0.0 for 0.0)
        return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)

    np.testing.assert_array_equal(bits(got.obstacles), bits(habitat_to_plane(pts[(h > 0.15) & (h < 1.5)]).reshape(-1, 2)))
    np.testing.assert_array_equal(bits(got.floor), bits(habitat_to_plane(pts[np.abs(h) <= 0.15]).reshape(-1, 2)))
    assert len(got.obstacles) and len(got.floor)


@pytest.mark.parametrize("hfov, width, height, stride", [(90.0, 256, 256, 1), (79.0, 640, 480, 2), (90.0, 64, 48, 3), (90.0, 65, 48, 1)])
def test_a_level_camera_bins_its_points_by_their_columns_as_each_point_alone(hfov, width, height, stride):
    # the column path must give every point the bin the per-point arctan2 gives it, whatever the
    # heading, the position (far from the origin) and the depth (down to min_depth); with an odd width
    # the middle column looks straight ahead, on a bin border (bins are relative to the camera axis)
    from dataclasses import replace

    from evaltool.data.pose import habitat_to_plane
    from evaltool.geometry.depth_points import classify_depth
    from evaltool.geometry.free_space import (
        _bearing_bins,
        _column_bins,
        frame_free_space,
        free_space_polygon_split,
    )
    from evaltool.geometry.projection import camera_plane_forward

    intr = CameraIntrinsics.from_hfov(hfov, width, height)
    rng = np.random.default_rng(width + stride)
    step = math.radians(0.5)
    n_bins = int(np.ceil(2 * np.pi / step))
    headings = [*rng.uniform(-math.pi, math.pi, 6), 0.0, math.pi / 2, 37 * step, -101 * step + 1e-12]
    unsafe_seen = floor_only = 0
    for k, heading in enumerate(headings):
        depth = rng.uniform(0.05, 6.0, size=(height, width)).astype(np.float32)
        if k % 3 != 2:  # a band of columns sees floor only (depths that vary down each column): bins
            # without an obstacle, where the farthest floor point is the range
            v = (np.arange(height) + 0.5 - intr.cy) / intr.fy
            band = depth[:, width // 4: width // 2]
            band[:] = 0.0
            below = v > 0.05
            band[below] = ((1.25 + rng.uniform(-0.1, 0.1, size=(below.sum(), band.shape[1]))) / v[below, None]).astype(np.float32)
        depth[rng.random(depth.shape) < 0.1] = 0.0  # invalid pixels: the gather path
        if k % 2:
            depth[: height // 2] = 0.0  # a sparse frame's top rows: the block path
        pos = [rng.uniform(-60, 60), 1.25, rng.uniform(-60, 60)]
        T = camera_pose_habitat(pos, heading)
        fp = classify_depth(depth, intr, T, 0.05, 10.0, 0.0, 0.15, 1.5, stride)
        assert fp.columns is not None and len(fp.columns.directions) == len(range(0, width, stride))
        cam, fwd = habitat_to_plane(T[:3, 3]), camera_plane_forward(T)
        for cols in (fp.columns, replace(fp.columns, error=2e-3)):  # the real bound, and one that forces per-point bins
            col_bins = _column_bins(fwd, cols, step, n_bins)
            unsafe_seen += int(np.count_nonzero(~col_bins[1]))
            for pts, which in ((fp.obstacles, cols.obstacle), (fp.floor, cols.floor)):
                b_pt, d_pt = _bearing_bins(cam, fwd, pts, step, n_bins)
                b_col, d_col = _bearing_bins(cam, fwd, pts, step, n_bins, which, col_bins)
                np.testing.assert_array_equal(b_col, b_pt)
                np.testing.assert_array_equal(d_col, d_pt)
            per_point = free_space_polygon_split(cam, fwd, fp.obstacles, fp.floor, step)
            np.testing.assert_array_equal(free_space_polygon_split(cam, fwd, fp.obstacles, fp.floor, step, cols), per_point)
            # each column's nearest obstacle and farthest floor point (random depths down each column)
            assert cols.nearest_obstacle is not None and cols.farthest_floor is not None
            np.testing.assert_array_equal(frame_free_space(cam, fwd, replace(fp, columns=cols), step), per_point)
        if k % 3 != 2:  # the band's bins have floor points only
            obstacle_bins = np.unique(_bearing_bins(cam, fwd, fp.obstacles, step, n_bins)[0])
            floor_bins = np.unique(_bearing_bins(cam, fwd, fp.floor, step, n_bins)[0])
            floor_only += len(np.setdiff1d(floor_bins, obstacle_bins))
    assert unsafe_seen > 0  # the forced bound left columns to the per-point path
    assert floor_only > 20


def test_column_extremes_need_float32_depths_and_a_small_bound_and_the_floor_is_computed_when_asked():
    from evaltool.data.pose import habitat_to_plane
    from evaltool.geometry.depth_points import classify_depth
    from evaltool.geometry.free_space import frame_free_space, free_space_polygon_split
    from evaltool.geometry.projection import camera_plane_forward

    intr = CameraIntrinsics.from_hfov(90.0, 40, 30)
    depth = np.random.default_rng(2).uniform(0.3, 5.0, size=(30, 40)).astype(np.float32)
    step = math.radians(0.5)
    near = camera_pose_habitat([1.0, 1.25, -2.0], 0.4)
    far = camera_pose_habitat([3e5, 1.25, -2.0], 0.4)  # 300 km out: distances round too coarsely for float32 depths
    for d, T, extremes in ((depth, near, True), (depth.astype(np.float64), near, False), (depth, far, False)):
        fp = classify_depth(d, intr, T, 0.05, 10.0, 0.0, 0.15, 1.5)
        assert fp.columns is not None and (fp.columns.farthest_floor is not None) is extremes
        assert (fp.columns.nearest_obstacle is not None) is extremes
        cam, fwd = habitat_to_plane(T[:3, 3]), camera_plane_forward(T)
        poly = frame_free_space(cam, fwd, fp, step)
        assert "floor" not in fp.__dict__ or not extremes  # not computed on the column path
        np.testing.assert_array_equal(poly, free_space_polygon_split(cam, fwd, fp.obstacles, fp.floor, step))
        assert fp.floor_count == len(fp.floor) > 0


def test_only_a_level_camera_with_a_positive_min_depth_gets_column_bearings():
    from evaltool.geometry.depth_points import classify_depth

    intr = CameraIntrinsics.from_hfov(90.0, 32, 32)
    depth = np.full((32, 32), 2.0, dtype=np.float32)
    level = camera_pose_habitat([0.0, 1.25, 0.0], 0.3)
    tilted = camera_pose_habitat([0.0, 1.25, 0.0], 0.3, 0.5236)
    assert classify_depth(depth, intr, level, 0.05, 10.0, 0.0, 0.15, 1.5).columns is not None
    assert classify_depth(depth, intr, tilted, 0.05, 10.0, 0.0, 0.15, 1.5).columns is None
    assert classify_depth(depth, intr, level, 0.0, 10.0, 0.0, 0.15, 1.5).columns is None  # points at the camera


@pytest.mark.parametrize("stride", [1, 2])
@pytest.mark.parametrize("frame", ["whole", "top rows left out", "holes"])
def test_a_level_camera_projects_each_run_of_equal_depth_wall_pixels_once(stride, frame):
    # the rows of a vertical wall share their column's depth: a level camera puts them at one
    # position, so classify_depth projects the first of each run only. What it gives must be every
    # distinct position of backproject's obstacle points, with their count, and the same polygon;
    # a tilted camera's points are all kept (their positions depend on the row)
    from evaltool.data.pose import habitat_to_plane
    from evaltool.geometry.depth_points import _pixel_columns, classify_depth
    from evaltool.geometry.free_space import frame_free_space, free_space_polygon_split
    from evaltool.geometry.grid import GridFrame
    from evaltool.geometry.projection import camera_plane_forward

    from .synthetic import box_walls, depth_image

    intr = CameraIntrinsics.from_hfov(90.0, 96, 80)
    walls = [*box_walls(-2.0, -1.5, 3.0, 2.5), (1.0, -0.4, 1.4, 0.3)]
    step = math.radians(0.5)
    rng = np.random.default_rng(11)
    # zero translation components and axis-aligned headings: positions whose terms are signed zeros
    for position, heading, pitch in (([0.2, 1.25, -0.3], 0.3, 0.0), ([0.2, 1.25, -0.3], 2.0, 0.0),
                                     ([0.2, 1.25, -0.3], -2.6, 0.0), ([0.0, 1.25, 0.0], 0.0, 0.0),
                                     ([0.0, 1.25, 0.0], math.pi / 2, 0.0), ([0.2, 1.25, -0.3], 0.3, -0.4)):
        T = camera_pose_habitat(position, heading, pitch)
        depth = depth_image(walls, intr, T)
        if frame == "top rows left out":
            depth[: 40 + (stride == 2)] = 0.0
        elif frame == "holes":
            depth[rng.random(depth.shape) < 0.05] = np.nan
        fp = classify_depth(depth, intr, T, 0.05, 10.0, 0.0, 0.15, 1.5, stride)
        d = depth[::stride, ::stride]
        only = np.zeros_like(depth)  # backproject of the strided pixels alone: the others invalid
        only[::stride, ::stride] = d
        pts, _ = backproject(only, intr, T, 0.05, 10.0)
        h = pts[:, 1]
        ref = habitat_to_plane(pts[(h > 0.15) & (h < 1.5)]).reshape(-1, 2)
        ref_floor = habitat_to_plane(pts[np.abs(h) <= 0.15]).reshape(-1, 2)
        assert fp.obstacle_count == len(ref) > 0
        np.testing.assert_array_equal(fp.floor, ref_floor)
        if pitch:
            assert fp.columns is None
            np.testing.assert_array_equal(fp.obstacles, ref)
            continue
        # the expected first pixels of runs, from the pixel grid
        hh = np.full(d.shape, np.nan)
        valid = np.isfinite(d) & (d >= 0.05) & (d < 10.0)
        hh[valid] = h
        obstacle = (hh > 0.15) & (hh < 1.5)
        repeat = np.zeros_like(obstacle)
        repeat[1:] = obstacle[1:] & obstacle[:-1] & (d[1:] == d[:-1])
        assert repeat.sum() > len(ref) // 2  # the walls' rows
        keep = (obstacle & ~repeat)[valid]
        np.testing.assert_array_equal(fp.obstacles, ref[keep[(hh[valid] > 0.15) & (hh[valid] < 1.5)]])
        np.testing.assert_array_equal(np.unique(fp.obstacles, axis=0), np.unique(ref, axis=0))
        cols = _pixel_columns(intr, stride)[0].reshape(d.shape)[obstacle & ~repeat]
        np.testing.assert_array_equal(fp.columns.obstacle, cols)
        cam, fwd = habitat_to_plane(T[:3, 3]), camera_plane_forward(T)
        np.testing.assert_array_equal(free_space_polygon_split(cam, fwd, fp.obstacles, fp.floor, step, fp.columns),
                                      free_space_polygon_split(cam, fwd, ref, ref_floor, step))
        np.testing.assert_array_equal(frame_free_space(cam, fwd, fp, step), free_space_polygon_split(cam, fwd, ref, ref_floor, step))
        grid = GridFrame(np.array([-4.0, -4.0]), 0.05, (160, 160))
        np.testing.assert_array_equal(np.unique(grid.to_flat(fp.obstacles)), np.unique(grid.to_flat(ref)))

