import math

import numpy as np
import pytest

from evaltool.data.pose import ros_to_habitat
from evaltool.errors import ConfigError, LogError
from evaltool.logs.bags import connections_for, iter_decoded, open_bag
from evaltool.logs.importer import import_log
from evaltool.logs.inspect import inspect_log
from evaltool.logs.profiles import load_profile
from evaltool.logs.reader import EpisodeLogReader

RS = "realsense_d435_single_depth_color_640x480.bag"


def test_realsense_bag_round_trip(shared_data, tmp_path):
    src = shared_data / "logs" / RS
    report = import_log(src, "realsense", "walk to the desk", tmp_path / "rs.mcap")
    assert (report.frames, report.color_paired) == (2, 1)
    assert any("pose: static" in s for s in report.stand_ins)
    depth_ref, color_ref = [], []
    with open_bag(src) as r:
        conns = connections_for(r, "/device_0/sensor_0/Depth_0/image/data", path=src)
        conns += connections_for(r, "/device_0/sensor_1/Color_0/image/data", path=src)
        for _, _, m in iter_decoded(r, conns, path=src):
            arr = m.data.view(np.uint16).reshape(m.height, m.width) if m.encoding == "mono16" else m.data.reshape(m.height, m.width, 3)
            (depth_ref if m.encoding == "mono16" else color_ref).append(arr)
    with EpisodeLogReader(tmp_path / "rs.mcap") as log:
        assert "pose: static" in log.metadata()["stand_ins"]
        assert log.episode().instruction.text == "walk to the desk"
        obs = list(log.observations())
    assert len(obs) == 2
    for o, ref in zip(obs, depth_ref, strict=True):
        assert o.depth.shape == (480, 640)
        assert o.intrinsics.fx == pytest.approx(390.43, abs=0.005) and o.intrinsics.width == 640
        np.testing.assert_array_equal(np.rint(o.depth * 1000).astype(np.uint16), ref)
    np.testing.assert_array_equal(obs[0].rgb, color_ref[0])  # colour 0.10 s from depth 0: paired, PNG lossless
    assert obs[0].extras["rgb_intrinsics"].fx == pytest.approx(613.20, abs=0.005)
    assert obs[1].rgb is None  # 0.27 s away: beyond the 0.15 s tolerance
    # static stand-in: camera 1 m above the origin, looking along ROS +x = Habitat -z
    np.testing.assert_allclose(obs[0].T_world_camera[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(obs[0].T_world_camera[:3, 3], [0, 1, 0], atol=1e-12)


def test_nav2_counts_and_pose_only_import(shared_data, tmp_path):
    src = shared_data / "logs" / "nav2_turtlebot.mcap"
    info = {t.topic: (t.msgtype, t.count) for t in inspect_log(src).topics}
    assert info["/odom"] == ("nav_msgs/msg/Odometry", 2639)
    assert info["/tf_static"][1] == 1 and inspect_log(src).duration_s == pytest.approx(97.355, abs=1e-3)
    report = import_log(src, "nav2", "go to the kitchen", tmp_path / "nav2.mcap", goal=(1.0, 0.0, 2.0))
    assert report.steps == 2639 and report.frames == 0
    with EpisodeLogReader(tmp_path / "nav2.mcap") as log:
        tr = log.trajectory()
        ep = log.episode()
    np.testing.assert_array_equal(ep.goal_positions, [[1.0, 0.0, 2.0]])
    # step 1000 against a direct lookup: map -> odom -> base_link (AMCL + odometry), converted to Habitat
    from tests.logs.test_tf import _buffer

    tf = _buffer(src)
    t = tr.extras["timestamp_ns"][1000]
    T = tf.lookup("map", "base_link", [t], tolerance_ns=10**9)[0]
    np.testing.assert_allclose(tr.positions[1000], ros_to_habitat(T[:3, 3]), atol=1e-9)
    assert tr.headings[1000] == pytest.approx(math.atan2(T[1, 0], T[0, 0]))
    assert np.linalg.norm(np.ptp(tr.positions, axis=0)) > 1.0


def _write_ros2_bag(path, *, depth_encoding="32FC1"):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    time = lambda ns: T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)  # noqa: E731
    header = lambda ns, f: T["std_msgs/msg/Header"](stamp=time(ns), frame_id=f)  # noqa: E731
    depth = np.array([[1.0, 2.0, 3.0, 4.0], [0.5, 0.25, 0.0, 8.0]], dtype=">f4")
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c_d = w.add_connection("/depth", "sensor_msgs/msg/Image", typestore=ts)
        c_c = w.add_connection("/color", "sensor_msgs/msg/Image", typestore=ts)
        c_i = w.add_connection("/depth_info", "sensor_msgs/msg/CameraInfo", typestore=ts)
        c_o = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        info = T["sensor_msgs/msg/CameraInfo"](
            header=header(0, "cam"), height=2, width=4, distortion_model="plumb_bob", d=np.zeros(5),
            k=np.array([2.0, 0, 2, 0, 2.0, 1, 0, 0, 1]), r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0,
            roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
        )  # fmt: skip
        w.write(c_i, 0, ts.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
        Pt, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
        for k in range(5):  # odometry at 0, 0.1, ..., 0.4 s: x = k m, yaw = k * 10 deg
            t = k * 100_000_000
            yaw = math.radians(10 * k)
            pose = T["geometry_msgs/msg/Pose"](position=Pt(x=float(k), y=0.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
            V = T["geometry_msgs/msg/Vector3"]
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](linear=V(x=0.0, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)),
            )  # fmt: skip
            w.write(c_o, t, ts.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
        for k, t in enumerate((50_000_000, 250_000_000)):  # depth at 0.05 s and 0.25 s, big endian, padded rows
            rows = np.zeros((2, 24), np.uint8)
            rows[:, :16] = (depth + k).astype(">f4").view(np.uint8).reshape(2, 16)
            img = T["sensor_msgs/msg/Image"](header=header(t, "cam"), height=2, width=4, encoding=depth_encoding, is_bigendian=1, step=24, data=rows.ravel())
            w.write(c_d, t, ts.serialize_cdr(img, "sensor_msgs/msg/Image"))
        bgr = np.zeros((2, 4, 3), np.uint8)
        bgr[..., 0] = 200  # blue
        col = T["sensor_msgs/msg/Image"](header=header(60_000_000, "cam"), height=2, width=4, encoding="bgr8", is_bigendian=0, step=12, data=bgr.ravel())
        w.write(c_c, 60_000_000, ts.serialize_cdr(col, "sensor_msgs/msg/Image"))
    return depth.astype(np.float32)


PROFILE = dict(depth_topic="/depth", depth_info_topic="/depth_info", color_topic="/color", pose="odom", pose_topic="/odom", world_frame="odom", camera_height_m=0.5)


def test_synthetic_ros2_bag_odometry_interpolation_and_encodings(tmp_path):
    depth = _write_ros2_bag(tmp_path / "bag")
    report = import_log(tmp_path / "bag", None, "x", tmp_path / "e.mcap", overrides=PROFILE)
    assert (report.frames, report.color_paired) == (2, 1)
    with EpisodeLogReader(tmp_path / "e.mcap") as log:
        obs = list(log.observations())
    np.testing.assert_allclose(obs[0].depth, depth, atol=5e-4)  # big endian, padded step, 32FC1 m -> 16UC1 mm
    np.testing.assert_allclose(obs[1].depth, depth + 1, atol=5e-4)
    np.testing.assert_array_equal(obs[0].rgb[..., 2], 200)  # bgr8 -> rgb: blue is the last channel
    assert obs[1].rgb is None
    # odometry interpolated at 0.25 s: x = 2.5 m, yaw = 25 deg; camera 0.5 m up
    np.testing.assert_allclose(obs[1].agent_position, ros_to_habitat([2.5, 0.0, 0.0]), atol=1e-9)
    assert obs[1].agent_heading == pytest.approx(math.radians(25))
    np.testing.assert_allclose(obs[1].T_world_camera[:3, 3], [0.0, 0.5, -2.5], atol=1e-9)


def test_bad_inputs_name_file_topic_and_time(tmp_path, shared_data):
    _write_ros2_bag(tmp_path / "bag", depth_encoding="rgb16")
    with pytest.raises(LogError, match=r"/depth at t=50000000 ns: unexpected depth encoding 'rgb16'"):
        import_log(tmp_path / "bag", None, "x", tmp_path / "e.mcap", overrides=PROFILE)
    assert not (tmp_path / "e.mcap").exists()  # no half-written output
    with pytest.raises(LogError, match=r"topic /nope not in the bag; topics: /color \(sensor_msgs/msg/Image\), /depth"):
        import_log(tmp_path / "bag", None, "x", tmp_path / "e.mcap", overrides={**PROFILE, "depth_topic": "/nope"})
    with pytest.raises(LogError, match=r"topic /depth_info: unsupported message type sensor_msgs/msg/CameraInfo \(expected nav_msgs/msg/Odometry\)"):
        import_log(tmp_path / "bag", None, "x", tmp_path / "e.mcap", overrides={**PROFILE, "pose_topic": "/depth_info"})
    src = shared_data / "logs" / "tf_example.bag"
    with pytest.raises(LogError, match=r"tf_example\.bag: tf: frame 'map' never appears"):
        import_log(src, "nav2", "x", tmp_path / "e.mcap")
    cut = tmp_path / "cut.bag"
    cut.write_bytes(src.read_bytes()[:5000])
    with pytest.raises(LogError, match=r"cut\.bag: cannot open ros1 bag"):
        inspect_log(cut)


def test_tf_chain_that_never_connects_in_time(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    T = ts.types
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]

    def tfm(parent, child, ns):
        hdr = T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id=parent)
        tr = T["geometry_msgs/msg/Transform"](translation=V(x=0.0, y=0.0, z=0.0), rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0))
        return T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](header=hdr, child_frame_id=child, transform=tr)])

    with Writer(tmp_path / "t.bag") as w:
        c = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        for k in range(3):  # map -> odom only in the first second, odom -> base_link only from 10 s on
            w.write(c, k + 1, ts.serialize_ros1(tfm("map", "odom", k * 100_000_000), "tf2_msgs/msg/TFMessage"))
            w.write(c, k + 10, ts.serialize_ros1(tfm("odom", "base_link", 10**10 + k * 100_000_000), "tf2_msgs/msg/TFMessage"))
    with pytest.raises(LogError, match=r"t\.bag: tf: the chain map -> base_link never connects at any of 3 pose times"):
        import_log(tmp_path / "t.bag", "nav2", "x", tmp_path / "e.mcap")


def test_profiles_validate():
    assert load_profile("realsense").pose == "static"
    with pytest.raises(ConfigError, match="did you mean 'nav2'"):
        load_profile("nav3")
    with pytest.raises(ConfigError, match="needs pose_topic"):
        load_profile(None, {"pose": "odom"})
