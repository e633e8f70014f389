from evaltool.cli.main import main


def test_inspect_and_import_commands(shared_data, tmp_path, capsys):
    assert main(["inspect", str(shared_data / "logs" / "tf_example_ros2")]) == 0
    out = capsys.readouterr().out
    assert "ros2 bag (sqlite3)" in out and "/tf         tf2_msgs/msg/TFMessage  517" in out
    out_log = tmp_path / "e.mcap"
    args = ["import", str(shared_data / "logs" / "tf_example.bag"), "--profile", "nav2", "--world-frame", "odom",
            "--base-frame", "base_footprint", "--instruction", "go", "-o", str(out_log)]  # fmt: skip
    assert main(args) == 0
    assert "517 steps" in capsys.readouterr().out
    assert main(["inspect", str(out_log)]) == 0
    rows = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines()[3:]}
    assert rows["/agent/step"] == ["evaltool.Step", "517"] and rows["/tf"] == ["foxglove.FrameTransform", "518"]


def test_errors_are_one_line_with_status_2(shared_data, tmp_path, capsys):
    args = ["import", str(shared_data / "logs" / "nav2_turtlebot.mcap"), "--depth-topic", "/camera", "--depth-info-topic", "/info",
            "--instruction", "go", "-o", str(tmp_path / "e.mcap")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "topic /info not in the bag; topics: /amcl_pose" in err
    (tmp_path / "bad.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    assert main(["inspect", str(tmp_path / "bad.mcap")]) == 2
    assert "truncated or corrupt MCAP" in capsys.readouterr().err
