"""Every file-system failure is one line naming the path and what happened, exit 2, in every command:
a read-only folder, a full disk, a name too long, a symlink loop, a dangling link. Where a write
fails, nothing half-written is left behind and what was there before is intact; after space is
freed, the rerun gives the result an undisturbed run gives."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.adversarial.fs import dangling, fill, full_fs, grow, readonly_dir, symlink_loop, too_long
from tests.runs.bench import build_tiny

LOOP = "too many levels of symbolic links"
LONG = "file name or path too long"


def _unwritable(err: str) -> bool:
    return "read-only file system" in err or "permission denied" in err


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(manifest dir, datasets root) of the built tiny benchmark (shared; tests copy before changing)."""
    mdir, out, _ = build_tiny(tmp_path_factory.mktemp("tiny"))
    return mdir, out


def _run_config(tmp_path: Path, tiny, limit: int = 2) -> Path:
    mdir, out = tiny
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"benchmark: test-tiny\nmanifest_dir: {mdir}\ndatasets_root: {out}\nbootstrap: 5\nlimit: {limit}\n")
    return cfg


# --- score ------------------------------------------------------------------------------------

@pytest.mark.bad_input("filesystem", "score")
def test_score_per_episode_in_a_read_only_folder(files, tmp_path, capsys):
    with readonly_dir(tmp_path / "ro") as ro:
        guard = Unchanged(tmp_path)
        code, out, err = run_cli(capsys, *files.score_args("--per-episode", ro / "pe.jsonl"))
        assert_error(code, err, ro / "pe.jsonl")
        assert _unwritable(err) and out == ""
        guard.check()


@pytest.mark.bad_input("filesystem", "score")
def test_score_per_episode_on_a_full_disk_keeps_the_old_file(files, tmp_path, capsys):
    with full_fs(tmp_path / "disk") as disk:
        target = disk / "pe.jsonl"
        code, _, err = run_cli(capsys, *files.score_args("--per-episode", target))
        assert code == 0, err
        before = target.read_bytes()
        pad = fill(disk)
        files.predictions.write_text(json.dumps({k: v[:2] for k, v in json.loads(files.predictions.read_text()).items()}))
        code, out, err = run_cli(capsys, *files.score_args("--per-episode", target))
        assert_error(code, err, target, "no space left on the device")
        assert target.read_bytes() == before  # the earlier rows, not a half-written file
        assert sorted(p.name for p in disk.iterdir()) == sorted([target.name, pad.name])  # no temporary file left


@pytest.mark.bad_input("filesystem", "score")
def test_score_per_episode_name_too_long(files, tmp_path, capsys):
    target = too_long(tmp_path, ".jsonl")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", target))
    assert_error(code, err, target.name[:40], LONG)
    guard.check()


@pytest.mark.bad_input("filesystem", "score")
def test_score_per_episode_through_a_symlink_loop(files, tmp_path, capsys):
    loop = symlink_loop(tmp_path)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", loop / "pe.jsonl"))
    assert_error(code, err, loop, LOOP)
    guard.check()


@pytest.mark.bad_input("filesystem", "score")
def test_score_episodes_file_is_a_symlink_loop(files, tmp_path, capsys):
    loop = symlink_loop(tmp_path)
    code, _, err = run_cli(capsys, "score", "--episodes", loop, "--gt", files.gt, "--predictions", files.predictions)
    assert_error(code, err, loop, LOOP)


@pytest.mark.bad_input("filesystem", "score")
def test_score_gt_is_a_dangling_link(files, tmp_path, capsys):
    link = dangling(tmp_path)
    code, _, err = run_cli(capsys, "score", "--episodes", files.episodes, "--gt", link, "--predictions", files.predictions)
    assert_error(code, err, link, "a symbolic link to a missing target")


@pytest.mark.bad_input("filesystem", "score")
def test_score_predictions_name_too_long(files, tmp_path, capsys):
    code, _, err = run_cli(capsys, "score", "--episodes", files.episodes, "--gt", files.gt,
                           "--predictions", too_long(tmp_path, ".json"))
    assert_error(code, err, LONG)


# --- run --------------------------------------------------------------------------------------

@pytest.mark.bad_input("filesystem", "run")
def test_run_out_in_a_read_only_folder(tiny, tmp_path, capsys):
    cfg = _run_config(tmp_path, tiny)
    with readonly_dir(tmp_path / "ro") as ro:
        guard = Unchanged(tmp_path, tiny[1])
        code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", ro / "run")
        assert_error(code, err, ro / "run")
        assert _unwritable(err)
        guard.check()


@pytest.mark.bad_input("filesystem", "run")
def test_run_on_a_full_disk_then_overwrite_gives_the_undisturbed_result(tiny, tmp_path, capsys):
    cfg = _run_config(tmp_path, tiny)
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", tmp_path / "reference")
    assert code == 0, err
    with full_fs(tmp_path / "disk", size="8k") as disk:
        code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", disk / "run")
        line = assert_error(code, err, disk / "run", "no space left on the device")
        assert "Traceback" not in line
        grow(disk)
        code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", disk / "run", "--overwrite")
        assert code == 0, err
        assert (disk / "run" / "predictions.json").read_text() == (tmp_path / "reference" / "predictions.json").read_text()
        assert not [p.name for p in (disk / "run").iterdir() if p.name.endswith(".tmp")]


@pytest.mark.bad_input("filesystem", "run")
def test_run_out_name_too_long(tiny, tmp_path, capsys):
    cfg = _run_config(tmp_path, tiny)
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", too_long(tmp_path))
    assert_error(code, err, LONG)
    guard.check()


@pytest.mark.bad_input("filesystem", "run")
def test_run_config_is_a_symlink_loop(tmp_path, capsys):
    loop = symlink_loop(tmp_path, "run.yaml")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--config", loop, "--quiet", "--out", tmp_path / "r")
    assert_error(code, err, loop, "symbolic links")
    guard.check()


# --- datasets ---------------------------------------------------------------------------------

@pytest.mark.bad_input("filesystem", "datasets")
def test_datasets_build_into_a_read_only_folder(tiny, tmp_path, capsys):
    with readonly_dir(tmp_path / "ro") as ro:
        code, _, err = run_cli(capsys, "datasets", "--manifests", tiny[0], "build", "--out", ro / "build")
        assert_error(code, err, ro / "build")
        assert _unwritable(err)


@pytest.mark.bad_input("filesystem", "datasets")
@pytest.mark.parametrize("stage", ["scene", "split"])
def test_datasets_build_on_a_full_disk_then_a_plain_rebuild(stage, tiny, tmp_path, capsys):
    """The disk fills while the scene or the split files are written: one line, and nothing of the
    failed build blocks the rerun (no --force needed) once space is free."""
    with full_fs(tmp_path / "disk", size="32m") as disk:
        out = disk / "build"
        if stage == "split":  # the scenes are there: the split's files are the first writes
            shutil.copytree(tiny[1] / "test-tiny" / "scenes", out / "test-tiny" / "scenes")
        fill(disk)
        code, _, err = run_cli(capsys, "datasets", "--manifests", tiny[0], "build", "--out", out)
        assert_error(code, err, out / "test-tiny", "no space left on the device")
        (disk / "pad").unlink()
        grow(disk)
        code, _, err = run_cli(capsys, "datasets", "--manifests", tiny[0], "build", "--out", out)
        assert code == 0, err
        split = out / "test-tiny" / "val_unseen"
        assert (split / "val_unseen.json.gz").read_bytes() == (tiny[1] / "test-tiny" / "val_unseen" / "val_unseen.json.gz").read_bytes()


@pytest.mark.bad_input("filesystem", "datasets")
def test_datasets_manifests_folder_is_a_symlink_loop(tmp_path, capsys):
    loop = symlink_loop(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", loop, "list")
    assert_error(code, err, loop)


# --- import -----------------------------------------------------------------------------------

@pytest.fixture
def bag(shared_data):
    return shared_data / "logs" / "nav2_turtlebot.mcap"


def _import(bag, output, *extra):
    return ["import", bag, "--profile", "nav2", "--instruction", "go to the kitchen", "-o", output, *extra]


@pytest.mark.bad_input("filesystem", "import")
def test_import_output_in_a_read_only_folder(bag, tmp_path, capsys):
    with readonly_dir(tmp_path / "ro") as ro:
        code, _, err = run_cli(capsys, *_import(bag, ro / "episode.mcap"))
        assert_error(code, err, ro / "episode.mcap")
        assert _unwritable(err)


@pytest.mark.bad_input("filesystem", "import")
def test_import_on_a_full_disk_leaves_nothing(bag, tmp_path, capsys):
    with full_fs(tmp_path / "disk", size="16k") as disk:
        code, _, err = run_cli(capsys, *_import(bag, disk / "episode.mcap"))
        assert_error(code, err, disk / "episode.mcap", "no space left on the device")
        assert list(disk.iterdir()) == []  # neither the log nor its .partial


@pytest.mark.bad_input("filesystem", "import")
def test_import_output_name_too_long(bag, tmp_path, capsys):
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(bag, too_long(tmp_path, ".mcap")))
    assert_error(code, err, LONG)
    guard.check()


@pytest.mark.bad_input("filesystem", "import")
def test_import_source_is_a_symlink_loop(tmp_path, capsys):
    loop = symlink_loop(tmp_path, "robot.mcap")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_import(loop, tmp_path / "episode.mcap"))
    assert_error(code, err, loop, LOOP)
    guard.check()


# --- inspect ----------------------------------------------------------------------------------

@pytest.mark.bad_input("filesystem", "inspect")
@pytest.mark.parametrize("make, needle", [(symlink_loop, LOOP), (dangling, "a symbolic link to a missing target"),
                                          (lambda d: too_long(d, ".mcap"), LONG)], ids=["loop", "dangling", "too-long"])
def test_inspect_a_path_that_cannot_be_opened(make, needle, tmp_path, capsys):
    code, out, err = run_cli(capsys, "inspect", make(tmp_path))
    assert_error(code, err, needle)
    assert out == ""


# --- report, regress --------------------------------------------------------------------------

@pytest.fixture
def run_folder(files, tmp_path, capsys):
    code, out, err = run_cli(capsys, *files.score_args("--format", "json"))
    assert code == 0, err
    d = tmp_path / "runs" / "agent"
    d.mkdir(parents=True)
    (d / "summary.json").write_text(out)
    return d


@pytest.mark.bad_input("filesystem", "report")
def test_report_run_folder_name_too_long(tmp_path, capsys):
    code, _, err = run_cli(capsys, "report", too_long(tmp_path))
    assert_error(code, err, LONG)


@pytest.mark.bad_input("filesystem", "report")
def test_report_reference_is_a_symlink_loop(run_folder, tmp_path, capsys):
    loop = symlink_loop(tmp_path, "paper.yaml")
    code, _, err = run_cli(capsys, "report", run_folder, "--reference", loop)
    assert_error(code, err, loop, "symbolic links")


@pytest.mark.bad_input("filesystem", "regress")
def test_regress_baseline_is_a_symlink_loop(run_folder, tmp_path, capsys):
    loop = symlink_loop(tmp_path, "baseline.json")
    code, _, err = run_cli(capsys, "regress", "--baseline", loop, run_folder)
    assert_error(code, err, loop)


# --- ablate, replay ---------------------------------------------------------------------------

@pytest.mark.bad_input("filesystem", "ablate")
def test_ablate_table_is_a_symlink_loop(tmp_path, capsys):
    loop = symlink_loop(tmp_path, "table.yaml")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "ablate", loop, "--out", tmp_path / "out", "--no-build")
    assert_error(code, err, loop, LOOP)
    guard.check()


@pytest.mark.bad_input("filesystem", "replay")
def test_replay_strategy_is_a_symlink_loop(tmp_path, capsys):
    loop = symlink_loop(tmp_path, "strategy.yaml")
    log = tmp_path / "episode.mcap"
    log.write_bytes(b"")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", "--strategy", loop, log)
    assert_error(code, err, loop, LOOP)
    guard.check()
