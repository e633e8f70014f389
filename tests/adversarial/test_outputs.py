"""Outputs never replace inputs or files evaltool did not write, in every command that writes
(``run``, ``replay``, ``ablate``, ``score``): each case is refused before any work, one line, exit 2,
and changes no file (``Unchanged``), or, where it must succeed, keeps every file it does not own."""

from __future__ import annotations

import gzip
import json
import shutil

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.runs.bench import build_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(manifest dir, datasets root, first episode id) of the built tiny benchmark (shared, read-only)."""
    mdir, out, build = build_tiny(tmp_path_factory.mktemp("tiny"))
    first = json.loads(gzip.open(build.episodes_path).read())["episodes"][0]["episode_id"]
    return mdir, out, str(first)


@pytest.fixture
def robot_mcap(shared_data):
    """A raw ROS2 robot recording (not an evaltool episode log)."""
    return shared_data / "logs" / "nav2_turtlebot.mcap"


def _run_argv(tiny, out, *extra):
    mdir, root, _ = tiny
    return ["run", "--benchmark", "test-tiny", "--manifests", mdir, "--datasets-root", root, "--policy", "reference",
            "--limit", "1", "--quiet", "--out", out, *extra]


def _copy(src, dst):
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    dst.chmod(0o644)
    return dst


# --- run: --overwrite removes only the run's own files; a foreign file in the way is refused -----------

@pytest.mark.bad_input("outputs", "run")
def test_run_overwrite_keeps_a_raw_robot_recording(tiny, robot_mcap, tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, *_run_argv(tiny, out, "--record"))
    assert code == 0, err
    raw = _copy(robot_mcap, out / "episodes" / "robot.mcap")
    notes = out / "notes.txt"
    notes.write_text("mine")
    guard = Unchanged(raw, notes, tiny[1] / "test-tiny")  # (the scene cache beside it may grow)
    code, _, err = run_cli(capsys, *_run_argv(tiny, out, "--record", "--overwrite"))
    assert code == 0, err
    guard.check()  # the recording and the notes are byte-identical, the datasets untouched
    manifest = json.loads((out / "manifest.json").read_text())
    assert "episodes/robot.mcap" not in manifest["files"]
    assert f"episodes/{tiny[2]}.mcap" in manifest["files"]


@pytest.mark.bad_input("outputs", "run")
@pytest.mark.parametrize("overwrite", [False, True], ids=["plain", "overwrite"])
def test_run_record_refuses_a_raw_recording_at_a_log_name(overwrite, tiny, robot_mcap, tmp_path, capsys):
    out = tmp_path / "run"
    _copy(robot_mcap, out / "episodes" / f"{tiny[2]}.mcap")
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_run_argv(tiny, out, "--record", *(["--overwrite"] if overwrite else [])))
    assert_error(code, err, out, f"episodes/{tiny[2]}.mcap", "not an evaltool episode log", "move it away")
    guard.check()


@pytest.mark.bad_input("outputs", "run")
def test_run_out_inside_the_datasets_root_is_refused(tiny, tmp_path, capsys):
    root = tmp_path / "build"
    shutil.copytree(tiny[1], root)
    guard = Unchanged(tmp_path)
    mdir = tiny[0]
    code, _, err = run_cli(capsys, "run", "--benchmark", "test-tiny", "--manifests", mdir, "--datasets-root", root,
                           "--quiet", "--out", root / "test-tiny" / "myrun")
    assert_error(code, err, "--out", "also an input", str(root))
    guard.check()


@pytest.mark.bad_input("outputs", "run")
@pytest.mark.parametrize("where", ["scenes-dir-flag", "episodes-dir-in-the-config"])
def test_run_out_inside_the_real_data_is_refused(where, tmp_path, capsys):
    data = tmp_path / "data"
    (data / "val_unseen").mkdir(parents=True)
    (data / "val_unseen" / "README").write_text("my data")
    key = "scenes_dir" if where.startswith("scenes") else "episodes_dir"
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"benchmark: r2r-ce\n{key}: {data}\nout: {data / 'val_unseen' / 'run'}\n")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet")
    assert_error(code, err, cfg, "out = ", "also an input", str(data))
    guard.check()


def _folder_with(tmp_path, robot_mcap, listed):
    """A run folder whose manifest lists ``listed``, with a user's notes and a raw recording beside."""
    from evaltool.runs.folder import RunFolder

    root = tmp_path / "run"
    f = RunFolder.open(root, config_hash="h1")
    f.write_manifest({"status": "complete"})
    f.close()
    doc = json.loads((root / "manifest.json").read_text())
    doc["files"] = listed
    (root / "manifest.json").write_text(json.dumps(doc))
    _copy(robot_mcap, root / "episodes" / "robot.mcap")
    (root / "notes.txt").write_text("mine")
    return root


@pytest.mark.bad_input("outputs", "library")
def test_overwrite_removes_only_what_the_manifest_lists(robot_mcap, tmp_path):
    from evaltool.runs.folder import RunFolder

    root = _folder_with(tmp_path, robot_mcap, ["manifest.json", "per_episode.jsonl", "trajectories.jsonl"])
    (root / "per_episode.jsonl").write_text('{"episode_id": "1", "status": "ok"}\n')
    guard = Unchanged(root / "episodes", root / "notes.txt")
    RunFolder.open(root, config_hash="h2", overwrite=True).close()
    guard.check()
    assert (root / "per_episode.jsonl").read_text() == ""  # the run's own rows went


@pytest.mark.bad_input("outputs", "library")
def test_a_manifest_listing_a_raw_recording_does_not_make_it_a_log_in_the_way(robot_mcap, tmp_path):
    """A manifest is trusted for what it lists: a listed log is the run's own, replaced by the new run."""
    from evaltool.runs.folder import RunFolder

    root = _folder_with(tmp_path, robot_mcap, ["manifest.json", "episodes/robot.mcap"])
    guard = Unchanged(root / "notes.txt")
    f = RunFolder(root, config_hash="h2", overwrite=True, logs=["robot"])
    f.close()
    guard.check()
    assert not (root / "episodes" / "robot.mcap").exists()


@pytest.mark.bad_input("outputs", "library")
def test_overwrite_never_follows_a_manifest_out_of_its_folder(robot_mcap, tmp_path):
    """A manifest listing ``../important.md``, a link to a file outside, or a log under a linked folder:
    nothing outside the run folder is removed."""
    from evaltool.runs.folder import RunFolder

    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "important.md").write_text("mine")
    (outside / "x.mcap").write_text("mine")
    root = _folder_with(tmp_path, robot_mcap, ["manifest.json", "../outside/important.md", "link.md", "logs/x.mcap"])
    (root / "link.md").symlink_to(outside / "important.md")
    (root / "logs").symlink_to(outside)
    guard = Unchanged(outside, root / "episodes", root / "notes.txt")
    RunFolder(root, config_hash="h2", overwrite=True).close()
    guard.check()


@pytest.mark.bad_input("outputs", "library")
def test_a_link_in_place_of_a_run_file_is_refused(tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.runs.folder import RunFolder

    root = tmp_path / "run"
    root.mkdir()
    target = tmp_path / "important.jsonl"
    target.write_text("my rows\n")
    (root / "per_episode.jsonl").symlink_to(target)
    guard = Unchanged(tmp_path)
    with pytest.raises(ConfigError, match="per_episode.jsonl is a link where the run writes a file"):
        RunFolder(root, overwrite=True)
    guard.check()


@pytest.mark.bad_input("outputs", "library")
def test_run_folder_files_are_listed_before_they_are_written(tmp_path):
    """A run killed after any write leaves a manifest that lists every file of its own."""
    import numpy as np

    from evaltool.data.trajectory import Trajectory
    from evaltool.io.run_files import listed_files
    from evaltool.runs.folder import RunFolder

    root = tmp_path / "run"
    f = RunFolder.open(root, config_hash="h1")
    f.write_manifest({"status": "running"})
    f.add_log("4")
    assert "episodes/4.mcap" in listed_files(root)
    f.add_prediction("4", Trajectory("4", np.zeros((2, 3)), True))
    assert "predictions.json" in listed_files(root)
    f.close()


# --- replay --out: never an input, never a run, a user's files kept without --overwrite ----------------

@pytest.fixture
def replay_in(tmp_path, robot_mcap):
    """(run folder with one log, a folder of logs, a strategy file)."""
    run = tmp_path / "run"
    _copy(robot_mcap, run / "episodes" / "1.mcap")
    (run / "manifest.json").write_text(json.dumps({"kind": "evaltool.run", "files": ["episodes/1.mcap"]}))
    (run / "per_episode.jsonl").write_text('{"episode_id": "1", "status": "ok", "sr": 1.0}\n')
    logs = tmp_path / "logs"
    _copy(robot_mcap, logs / "a.mcap")
    strategy = tmp_path / "s.yaml"
    strategy.write_text("label: oracle\npolicy_config: {decision_maker: oracle, semantic_scope: none}\n")
    return run, logs, strategy


def _notes(logs):
    notes = logs.parent / "notes.txt"
    notes.write_text("mine")
    return notes


REPLAY_INPUT_CASES = {
    "out-is-the-run": (lambda r, lg, s: ([r], r), "also an input"),
    "out-inside-the-run": (lambda r, lg, s: ([r], r / "replay"), "also an input"),
    "log-of-a-run-out-is-its-run": (lambda r, lg, s: ([r / "episodes" / "1.mcap"], r), "also an input"),
    "log-of-a-run-out-in-its-episodes": (lambda r, lg, s: ([r / "episodes" / "1.mcap"], r / "episodes"), "also an input"),
    "out-is-the-folder-of-logs": (lambda r, lg, s: ([lg], lg), "also an input"),
    "out-is-the-strategy-file": (lambda r, lg, s: ([lg], s), "also an input"),
    "out-is-an-existing-file": (lambda r, lg, s: ([lg], _notes(lg)), "is an existing file"),
}


@pytest.mark.bad_input("outputs", "replay")
@pytest.mark.parametrize("case", sorted(REPLAY_INPUT_CASES))
def test_replay_out_onto_an_input_is_refused(case, replay_in, tmp_path, capsys):
    run, logs, strategy = replay_in
    make, needle = REPLAY_INPUT_CASES[case]
    sources, out = make(run, logs, strategy)
    guard = Unchanged(tmp_path)
    code, stdout, err = run_cli(capsys, "replay", *sources, "--strategy", strategy, "--out", out, "--overwrite")
    assert_error(code, err, "--out", needle)
    assert stdout == ""
    guard.check()


@pytest.mark.bad_input("outputs", "replay")
def test_replay_out_under_the_scenes_root_is_refused(replay_in, tmp_path, capsys):
    run, logs, strategy = replay_in
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", logs, "--strategy", strategy, "--scenes-root", scenes, "--out", scenes / "r")
    assert_error(code, err, "--out", "also an input", str(scenes))
    guard.check()


USER_FILES = {
    "per-episode-rows": ("per_episode.jsonl", '{"episode_id": "7", "my": "rows"}\n', "per_episode.jsonl, not written by evaltool"),
    "replay-json-of-someone-else": ("replay.json", '{"kind": "my-notes"}\n', "replay.json, not written by evaltool"),
}


@pytest.mark.bad_input("outputs", "replay")
@pytest.mark.parametrize("case", sorted(USER_FILES))
def test_replay_keeps_a_users_file_in_out(case, replay_in, tmp_path, capsys):
    run, logs, strategy = replay_in
    name, text, needle = USER_FILES[case]
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text(text)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", logs, "--strategy", strategy, "--out", out)
    assert_error(code, err, out, needle, "--overwrite")
    guard.check()


@pytest.mark.bad_input("outputs", "replay")
def test_replay_never_writes_into_another_run(replay_in, tmp_path, capsys):
    run, logs, strategy = replay_in
    other = tmp_path / "other-run"
    shutil.copytree(run, other)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", logs, "--strategy", strategy, "--out", other, "--overwrite")
    assert_error(code, err, other, "holds a run (manifest.json)")
    guard.check()


@pytest.mark.bad_input("outputs", "replay")
def test_replay_out_that_holds_a_folder_at_a_file_name(replay_in, tmp_path, capsys):
    run, logs, strategy = replay_in
    out = tmp_path / "out"
    (out / "per_episode.jsonl").mkdir(parents=True)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", logs, "--strategy", strategy, "--out", out, "--overwrite")
    assert_error(code, err, out, "per_episode.jsonl is an existing folder")
    guard.check()


@pytest.mark.bad_input("outputs", "library")
def test_replay_out_of_an_earlier_replay_needs_overwrite(replay_in, tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.replay.open_loop import ReplayOptions
    from evaltool.replay.run import check_out
    from evaltool.replay.strategy import load_strategy

    run, logs, strategy = replay_in
    out = tmp_path / "out"
    out.mkdir()
    (out / "replay.json").write_text(json.dumps({"kind": "evaltool.replay", "rows": []}))
    (out / "per_episode.jsonl").write_text('{"log": "a.mcap", "status": "failed"}\n')
    from evaltool.replay.folder import ReplayFolder

    guard = Unchanged(tmp_path)
    s = [load_strategy(strategy)]
    check_out(out, [logs], s, ReplayOptions())  # its own files: the replay folder decides (replace or resume)
    with pytest.raises(ConfigError, match="already holds a replay"):
        ReplayFolder(out, "key", result_file="replay.json", rows_file="per_episode.jsonl")
    guard.check()
    ReplayFolder(out, "key", result_file="replay.json", rows_file="per_episode.jsonl", overwrite=True).close(None)


# --- ablate --out: report files no session wrote are kept; --out is no input ---------------------------

TABLE = """\
table: tiny
title: Tiny table
base: {policy: reference}
splits: [{benchmark: test-tiny, split: val_unseen, metrics: [sr, spl]}]
default: ref
rows:
  - {name: ref}
"""


@pytest.fixture
def table(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TABLE)
    return path


def _ablate(table, out, tiny, *extra):
    mdir, root, _ = tiny
    return ["ablate", table, "--out", out, "--manifest-dir", mdir, "--datasets-root", root, "--quiet", "--jobs", "1",
            "--episodes", "1", "--no-examples", *extra]


ABLATE_USER_FILES = {
    "readme": "README.md",
    "session-json": "ablate.json",
    "run-dirs": "run_dirs.txt",
    "table-markdown": "tables/tiny.md",
    "table-csv": "tables/tiny.csv",
    "table-figure": "tables/tiny.png",
}


@pytest.mark.bad_input("outputs", "ablate")
@pytest.mark.parametrize("case", sorted(ABLATE_USER_FILES))
def test_ablate_keeps_a_users_file_in_out(case, table, tiny, tmp_path, capsys):
    name = ABLATE_USER_FILES[case]
    out = tmp_path / "out"
    (out / name).parent.mkdir(parents=True, exist_ok=True)
    (out / name).write_text('{"mine": true}\n')
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_ablate(table, out, tiny))
    assert_error(code, err, out, name, "not written by evaltool", "--overwrite")
    assert not (out / "runs").exists()
    guard.check()


@pytest.mark.bad_input("outputs", "ablate")
def test_ablate_out_inside_the_datasets_root_is_refused(table, tiny, tmp_path, capsys):
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_ablate(table, tiny[1] / "reports", tiny))
    assert_error(code, err, "--out", "also an input", str(tiny[1]))
    guard.check()


@pytest.mark.bad_input("outputs", "ablate")
def test_ablate_report_name_that_is_a_folder(table, tiny, tmp_path, capsys):
    out = tmp_path / "out"
    (out / "tables" / "tiny.tex").mkdir(parents=True)
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_ablate(table, out, tiny, "--overwrite"))
    assert_error(code, err, out, "tables/tiny.tex is an existing folder")
    guard.check()


@pytest.mark.bad_input("outputs", "ablate")
def test_ablate_replaces_only_with_overwrite_and_lists_what_it_wrote(table, tiny, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "README.md").write_text("my readme\n")
    (out / "keep.txt").write_text("mine\n")
    guard = Unchanged(table, out / "keep.txt", tiny[1] / "test-tiny")
    code, _, err = run_cli(capsys, *_ablate(table, out, tiny, "--overwrite"))
    assert code == 0, err
    guard.check()
    session = json.loads((out / "ablate.json").read_text())
    assert {"README.md", "ablate.json", "run_dirs.txt", "tables/tiny.md", "tables/tiny.csv"} <= set(session["files"])
    assert "keep.txt" not in session["files"]
    # a second session over the same folder recognises every file the first one wrote
    guard = Unchanged(out / "keep.txt", tiny[1] / "test-tiny")
    code, _, err = run_cli(capsys, *_ablate(table, out, tiny))
    assert code == 0, err
    guard.check()


@pytest.mark.bad_input("outputs", "library")
def test_reports_of_an_older_session_are_recognised(tmp_path):
    """An ablate.json from before its ``files`` list: its tables' reports and its own files are ours."""
    from types import SimpleNamespace

    from evaltool.ablate.outputs import check_reports
    from evaltool.errors import ConfigError

    out = tmp_path / "out"
    (out / "tables").mkdir(parents=True)
    session = {"tables": [{"table": "tiny", "reports": {"md": "tables/tiny.md", "png": "tables/tiny.png"}}], "runs": {}}
    (out / "ablate.json").write_text(json.dumps(session))
    for name in ("README.md", "run_dirs.txt", "tables/tiny.md", "tables/tiny.png"):
        (out / name).write_text("x")
    guard = Unchanged(tmp_path)
    check_reports(out, [SimpleNamespace(id="tiny")])
    (out / "tables" / "other.md").write_text("mine")
    with pytest.raises(ConfigError, match="tables/other.md, not written by evaltool"):
        check_reports(out, [SimpleNamespace(id="tiny"), SimpleNamespace(id="other")])
    guard.check(out / "tables" / "other.md")


# --- score --per-episode: never inside a data folder it reads -------------------------------------------

@pytest.mark.bad_input("outputs", "score")
def test_score_per_episode_inside_the_graph_folder_is_refused(files, real, tmp_path, capsys):
    graphs = tmp_path / "graphs"
    shutil.copytree(real.graphs, graphs)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--distance", f"graph:{graphs}", "--per-episode", graphs / "rows.jsonl"))
    assert_error(code, err, "--per-episode", "also an input", str(graphs))
    guard.check()
