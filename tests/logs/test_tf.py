import math

import numpy as np
import pytest

from evaltool.errors import LogError
from evaltool.logs.bags import connections_for, iter_decoded, open_bag
from evaltool.logs.tf import TfBuffer


def yaw_quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_chained_lookup_interpolates_each_edge():
    tf = TfBuffer()
    tf.add("map", "odom", 0, (10.0, 0.0, 0.0), yaw_quat(0.0), static=True)
    tf.add("odom", "base", 0, (0.0, 0.0, 0.0), yaw_quat(0.0))
    tf.add("odom", "base", 1_000_000_000, (2.0, 0.0, 0.0), yaw_quat(math.pi / 2))
    tf.add("base", "camera", 0, (0.0, 1.0, 0.5), yaw_quat(0.0), static=True)
    T = tf.lookup("map", "camera", [500_000_000])[0]
    # base at (11, 0, 0) with yaw 45 deg; camera 1 m to the base's left, 0.5 m up
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(T[:3, 3], [11.0 - c, c, 0.5], atol=1e-12)
    np.testing.assert_allclose(T[:2, 0], [c, c], atol=1e-12)
    # the inverse direction walks the same edges backwards
    np.testing.assert_allclose(tf.lookup("camera", "map", [500_000_000])[0], np.linalg.inv(T), atol=1e-12)


def test_chain_that_never_connects_and_out_of_range_times():
    tf = TfBuffer("x.bag")
    tf.add("map", "odom", 0, (0, 0, 0), (0, 0, 0, 1), static=True)
    tf.add("odom", "base", 0, (0, 0, 0), (0, 0, 0, 1))
    tf.add("odom", "base", 10, (0, 0, 0), (0, 0, 0, 1))
    tf.add("world", "camera", 0, (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(LogError, match=r"x\.bag: tf: no chain of transforms connects 'map' to 'camera'"):
        tf.lookup("map", "camera", [0])
    with pytest.raises(LogError, match=r"frame 'lidar' never appears \(frames: base, camera, map, odom, world\)"):
        tf.lookup("map", "lidar", [0])
    with pytest.raises(LogError, match=r"odom -> base is known from t=0 to 10 ns; no transform at t=50 ns"):
        tf.lookup("map", "base", [5, 50], tolerance_ns=0)


def _buffer(path):
    tf = TfBuffer(path)
    with open_bag(path) as r:
        conns = connections_for(r, "/tf", path=path) + connections_for(r, "/tf_static", path=path)
        for conn, _, msg in iter_decoded(r, conns, path=path):
            tf.add_tf_message(msg, static=conn.topic == "/tf_static")
    return tf


def test_ros1_and_ros2_tf_example_bags_agree(shared_data):
    ros1 = _buffer(shared_data / "logs" / "tf_example.bag")
    ros2 = _buffer(shared_data / "logs" / "tf_example_ros2")
    assert ros1.frames == ros2.frames == {"odom", "base_footprint", "base_link"}
    times = ros1.edge_times("odom", "base_footprint")
    assert len(times) == 517
    np.testing.assert_array_equal(times, ros2.edge_times("odom", "base_footprint"))
    query = times[0] + (times[-1] - times[0]) * np.arange(50, dtype=np.int64) // 49
    a = ros1.lookup("odom", "base_link", query)
    b = ros2.lookup("odom", "base_link", query)
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert np.ptp(a[:, 0, 3]) > 0.1  # the robot moves: the check is not vacuous
