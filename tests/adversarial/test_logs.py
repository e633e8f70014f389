"""``evaltool inspect`` and ``evaltool import`` on damaged logs, bad flags, bad profiles, bad outputs."""

from __future__ import annotations

import shutil

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli

# --- inspect ------------------------------------------------------------------------------------


def _cut(src, dst, fraction):
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


def _bag(shared_data):
    return shared_data / "logs" / "tf_example.bag"


def _mcap(shared_data):
    return shared_data / "logs" / "nav2_turtlebot.mcap"


INSPECT_CASES = {
    "empty-bag": (lambda d, t: (t / "e.bag").write_bytes(b"") and None or t / "e.bag", "cannot open ros1 bag"),
    "text-as-bag": (lambda d, t: (t / "x.bag").write_text("hello\n") and t / "x.bag", "cannot open ros1 bag"),
    "truncated-bag": (lambda d, t: _cut(_bag(d), t / "cut.bag", 0.5), "cannot open ros1 bag"),
    "truncated-mcap-hint-names-inspect": (lambda d, t: _cut(_mcap(d), t / "cut.mcap", 0.2), "`evaltool inspect --recover`"),
    "empty-mcap": (lambda d, t: (t / "e.mcap").write_bytes(b"") and None or t / "e.mcap", "truncated or corrupt MCAP"),
    "folder-without-metadata": (lambda d, t: (t / "bagdir").mkdir() or t / "bagdir", "not a ROS2 bag"),
    "unknown-kind": (lambda d, t: (t / "log.txt").write_text("x") and t / "log.txt", "unknown log type"),
    "missing": (lambda d, t: t / "nope.mcap", "no such file or folder"),
}


@pytest.mark.parametrize("case", sorted(INSPECT_CASES))
def test_inspect_damaged_input(case, shared_data, tmp_path, capsys):
    make, needle = INSPECT_CASES[case]
    target = make(shared_data, tmp_path)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "inspect", target)
    assert_error(code, err, target, needle)
    guard.check()


def test_inspect_ros2_folder_with_broken_metadata_is_one_line(shared_data, tmp_path, capsys):
    d = tmp_path / "bag"
    shutil.copytree(shared_data / "logs" / "tf_example_ros2", d)
    (d / "metadata.yaml").chmod(0o644)
    (d / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    code, _, err = run_cli(capsys, "inspect", d)
    assert_error(code, err, d, "cannot open ros2 bag")


def test_inspect_ros2_folder_with_truncated_database(shared_data, tmp_path, capsys):
    d = tmp_path / "bag"
    shutil.copytree(shared_data / "logs" / "tf_example_ros2", d)
    for db in d.glob("*.db3"):
        db.chmod(0o644)
        _cut(db, db, 0.1)
    code, _, err = run_cli(capsys, "inspect", d)
    assert_error(code, err, d, "cannot open ros2 bag")


def test_inspect_recover_keeps_the_prefix(shared_data, tmp_path, capsys):
    cut = _cut(_mcap(shared_data), tmp_path / "cut.mcap", 0.5)
    code, out, err = run_cli(capsys, "inspect", cut, "--recover")
    assert code == 0, err
    # one chunk holds the whole recording: nothing before the damage survives, and it says why
    assert "mcap (recovered)" in out and "damaged after 0 messages" in out and "(the file ends early)" in out


# --- import -------------------------------------------------------------------------------------

def _import(src, out, *extra):
    return ["import", str(src), "--profile", "nav2", "--world-frame", "odom", "--base-frame", "base_footprint",
            "--instruction", "go", "-o", str(out), *extra]


@pytest.fixture
def bag(shared_data, tmp_path):
    dst = tmp_path / "src" / "tf_example.bag"
    dst.parent.mkdir()
    shutil.copyfile(_bag(shared_data), dst)
    return dst


IMPORT_FLAG_CASES = {
    "goal-nan": (["--goal", "nan,0,0"], "--goal: expected three finite numbers"),
    "goal-inf": (["--goal", "1,inf,0"], "--goal: expected three finite numbers"),
    "goal-two-values": (["--goal", "1,2"], "--goal: expected three finite numbers"),
    "goal-words": (["--goal", "north"], "--goal: expected three finite numbers"),
    "max-frames-zero": (["--max-frames", "0"], "--max-frames = 0"),
    "max-frames-negative": (["--max-frames", "-3"], "--max-frames = -3"),
    "sync-tolerance-nan": (["--sync-tolerance", "nan"], "--sync-tolerance = nan"),
    "pose-tolerance-negative": (["--pose-tolerance", "-1"], "--pose-tolerance = -1.0"),
    "pose-source-unknown": (["--pose", "gps"], "pose must be one of"),
}


@pytest.mark.parametrize("case", sorted(IMPORT_FLAG_CASES))
def test_import_bad_flag_before_any_work(case, bag, tmp_path, capsys):
    extra, needle = IMPORT_FLAG_CASES[case]
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, tmp_path / "out.mcap", *extra))
    assert_error(code, err, needle)
    guard.check()


def test_import_output_onto_its_source_is_refused(bag, tmp_path, capsys):
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, bag, "--overwrite"))
    assert_error(code, err, bag, "also an input")
    guard.check()


def test_import_output_into_a_ros2_source_folder_is_refused(shared_data, tmp_path, capsys):
    d = tmp_path / "ros2"
    shutil.copytree(shared_data / "logs" / "tf_example_ros2", d)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(d, d / "episode.mcap"))
    assert_error(code, err, d / "episode.mcap", "also an input")
    guard.check()


def test_import_output_onto_the_profile_is_refused(bag, tmp_path, capsys):
    prof = tmp_path / "p.yaml"
    prof.write_text("pose: tf\nworld_frame: odom\nbase_frame: base_footprint\n")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "import", bag, "--profile", prof, "--instruction", "go", "-o", prof, "--overwrite")
    assert_error(code, err, prof, "also an input")
    guard.check()


def test_import_output_that_is_a_folder(bag, tmp_path, capsys):
    (tmp_path / "logs").mkdir()
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, tmp_path / "logs"))
    assert_error(code, err, tmp_path / "logs", "existing folder")
    guard.check()


def test_import_over_an_unrelated_file_needs_overwrite(bag, tmp_path, capsys):
    other = tmp_path / "thesis.mcap"
    other.write_bytes(b"\x89MCAP0\r\nsomeone else's recording")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, other))
    assert_error(code, err, other, "--overwrite")
    guard.check()
    assert run_cli(capsys, *_import(bag, other, "--overwrite"))[0] == 0
    guard.check(other)


def test_import_replaces_an_episode_log_it_wrote(bag, tmp_path, capsys):
    out = tmp_path / "e.mcap"
    assert run_cli(capsys, *_import(bag, out, "--max-frames", "5"))[0] == 0
    code, stdout, err = run_cli(capsys, *_import(bag, out, "--max-frames", "7"))
    assert code == 0, err
    assert "7 steps" in stdout
    code, stdout, _ = run_cli(capsys, "inspect", out)
    assert code == 0 and any(line.split()[:3] == ["/agent/step", "evaltool.Step", "7"] for line in stdout.splitlines())


PROFILE_CASES = {
    "yaml-syntax": ("pose: [tf\n", "invalid YAML at line"),
    "wrong-type": ("sync_tolerance_s: fast\n", "sync_tolerance_s = 'fast': expected float"),
    "nan-tolerance": ("pose_tolerance_s: .nan\n", "pose_tolerance_s = nan"),
    "max-frames-zero": ("max_frames: 0\n", "max_frames = 0"),
    "unknown-field": ("pose_topc: /odom\n", "did you mean 'pose_topic'"),
    "not-a-mapping": ("- tf\n- odom\n", "a profile is a mapping"),
    "topic-not-text": ("depth_topic: 5\ndepth_info_topic: /info\n", "depth_topic = 5"),
}


@pytest.mark.parametrize("case", sorted(PROFILE_CASES))
def test_import_bad_profile_file(case, bag, tmp_path, capsys):
    text, needle = PROFILE_CASES[case]
    prof = tmp_path / "robot.yaml"
    prof.write_text(text)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "import", bag, "--profile", prof, "--instruction", "go", "-o", tmp_path / "o.mcap")
    assert_error(code, err, prof, needle)
    guard.check()


def test_import_unknown_profile_name_suggests(bag, tmp_path, capsys):
    code, _, err = run_cli(capsys, "import", bag, "--profile", "nav", "--instruction", "go", "-o", tmp_path / "o.mcap")
    assert_error(code, err, "unknown profile 'nav'", "did you mean 'nav2'")


def test_import_truncated_source(shared_data, tmp_path, capsys):
    cut = _cut(_bag(shared_data), tmp_path / "cut.bag", 0.6)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(cut, tmp_path / "o.mcap"))
    assert_error(code, err, cut)
    guard.check()


def test_import_missing_source(tmp_path, capsys):
    code, _, err = run_cli(capsys, *_import(tmp_path / "nope.bag", tmp_path / "o.mcap"))
    assert_error(code, err, tmp_path / "nope.bag")


def test_import_never_clobbers_an_unrelated_temporary_name(bag, tmp_path, capsys):
    out = tmp_path / "e.mcap"
    partial = tmp_path / "e.mcap.partial"
    partial.write_text("someone's file that happens to have this name")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, out))
    assert_error(code, err, partial, "--overwrite")
    guard.check()


def test_score_of_a_run_folder_with_a_damaged_log_hints_the_right_command(bag, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    assert run_cli(capsys, *_import(bag, run / "e.mcap", "--goal", "1,0,1", "--max-frames", "20"))[0] == 0
    _cut(run / "e.mcap", run / "e.mcap", 0.7)
    code, _, err = run_cli(capsys, "score", run)
    line = assert_error(code, err, run / "e.mcap", "`evaltool inspect --recover`")
    assert "recover=True" not in line and "pass --recover" not in line


def test_score_of_a_run_folder_refuses_a_far_logged_position(tmp_path, capsys):
    """(The writer already refuses NaN; a position 300 km away is written but refused when scored.)"""
    bad, needle = 3.0e5, "beyond"
    from evaltool.logs.recorder import EpisodeRecorder, RecorderConfig
    from evaltool.logs.writer import LogConfig
    from tests.logs.conftest import make_episode

    run = tmp_path / "run"
    log = run / "episodes" / "7.mcap"
    with EpisodeRecorder(log, make_episode("7"), RecorderConfig(log=LogConfig(rgb_format="png"), record_depth=False)) as rec:
        rec.on_step([1.0, 0.0, 2.0], 0.0, None, None)
        rec.on_step([1.0, bad, 1.75], 0.0, 1, None)
        rec.on_step([1.0, 0.0, 1.5], 0.0, 0, None)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "score", run)
    assert_error(code, err, log, "episode 7", "/agent/step position[1]", needle)
    guard.check()
