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



# --- ablate -----------------------------------------------------------------------------------

TINY_TABLE = """table: tiny
base: {policy: sparsenav, policy_config: {decision_maker: oracle, semantic_scope: none}}
splits: [{benchmark: test-tiny, split: val_unseen, metrics: [sr, spl, ne]}]
default: ref
rows:
  - {name: ref, run: {policy: reference}}
  - {name: oracle}
"""


@pytest.mark.slow
@pytest.mark.bad_input("filesystem", "ablate")
def test_ablate_on_a_full_disk_resumes_to_the_undisturbed_result(tiny, tmp_path, capsys):
    """The disk fills in the second row's run: one line; once space is free, the plain rerun resumes
    and every row's predictions equal an undisturbed session's."""
    table = tmp_path / "tiny.yaml"
    table.write_text(TINY_TABLE)

    def ablate(out):
        return run_cli(capsys, "ablate", table, "--out", out, "--datasets-root", tiny[1], "--manifest-dir", tiny[0], "--no-build",
                       "--episodes", "3", "--jobs", "1", "--quiet", "--no-examples", "--bootstrap", "10")

    code, _, err = ablate(tmp_path / "reference")
    assert code == 0, err
    with full_fs(tmp_path / "disk", size="24k") as disk:
        code, _, err = ablate(disk / "out")
        assert_error(code, err, disk / "out", "no space left on the device")
        grow(disk)
        code, _, err = ablate(disk / "out")
        assert code == 0, err
        resumed = sorted((disk / "out").rglob("predictions.json"))
        assert len(resumed) == 2
        for p in resumed:
            assert p.read_text() == (tmp_path / "reference" / p.relative_to(disk / "out")).read_text()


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


# --- a path that cannot be opened, in every command --------------------------------------------

class Inputs:
    """The inputs each command needs, made on demand (a case asks only for its own)."""

    def __init__(self, request, tmp_path: Path):
        self.request, self.tmp = request, tmp_path

    def __getattr__(self, name: str):
        return self.request.getfixturevalue(name)

    def log(self) -> Path:
        p = self.tmp / "episode.mcap"
        p.write_bytes(b"")
        return p


#: command -> (argv with the path as the input the case breaks, argv with it as the output)
PATHS = {
    "score": (lambda c, p: ["score", "--episodes", p, "--gt", c.files.gt, "--predictions", c.files.predictions],
              lambda c, p: c.files.score_args("--per-episode", p)),
    "score-gt": (lambda c, p: ["score", "--episodes", c.files.episodes, "--gt", p, "--predictions", c.files.predictions], None),
    "run": (lambda c, p: ["run", "--config", p, "--quiet", "--out", c.tmp / "r"],
            lambda c, p: ["run", "--config", _run_config(c.tmp, c.tiny), "--quiet", "--out", p]),
    "import": (lambda c, p: _import(p, c.tmp / "episode.mcap"), lambda c, p: _import(c.bag, p)),
    "inspect": (lambda c, p: ["inspect", p], None),
    "report": (lambda c, p: ["report", c.run_folder, "--reference", p], None),
    "report-folder": (lambda c, p: ["report", p], None),
    "regress": (lambda c, p: ["regress", "--baseline", p, c.run_folder], None),
    "ablate": (lambda c, p: ["ablate", p, "--out", c.tmp / "out", "--no-build"], None),
    "replay": (lambda c, p: ["replay", "--strategy", p, c.log()], None),
    "datasets": (lambda c, p: ["datasets", "--manifests", p, "list"], None),
}

BROKEN = {
    "symlink-loop": (lambda d: symlink_loop(d, "input.yaml"), LOOP),
    "dangling-link": (lambda d: dangling(d, "input.yaml"), "a symbolic link to a missing target"),
    "name-too-long": (lambda d: too_long(d, ".yaml"), LONG),
}
#: what a command says that checks the path before opening it: the path and that it is not there
NOT_THERE = {"report-folder": "no summary.json", "regress": "no baseline file", "datasets": "does not exist"}


def _cases(side: int):
    for command, argvs in sorted(PATHS.items()):
        if argvs[side] is None:
            continue
        for broken in sorted(BROKEN):
            if side == 1 and broken == "dangling-link":
                continue  # an output through a dangling link is written at its target: not a failure
            yield pytest.param(command, broken, id=f"{command}-{broken}",
                               marks=pytest.mark.bad_input("filesystem", command.split("-")[0]))


@pytest.mark.parametrize("command, broken", list(_cases(0)))
def test_an_input_path_that_cannot_be_opened(command, broken, request, tmp_path, capsys):
    make, needle = BROKEN[broken]
    path = make(tmp_path)
    argv = PATHS[command][0](Inputs(request, tmp_path), path)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *argv)
    line = assert_error(code, err, path.name[:60])
    assert needle in line or NOT_THERE.get(command, needle) in line, line
    assert out == ""
    guard.check()


@pytest.mark.parametrize("command, broken", list(_cases(1)))
def test_an_output_path_that_cannot_be_written(command, broken, request, tmp_path, capsys):
    make, needle = BROKEN[broken]
    path = make(tmp_path) / "out" if broken == "symlink-loop" else make(tmp_path)
    argv = PATHS[command][1](Inputs(request, tmp_path), path)
    guard = Unchanged(tmp_path, *([request.getfixturevalue("tiny")[1]] if command == "run" else []))
    code, _, err = run_cli(capsys, *argv)
    assert_error(code, err, needle)
    guard.check()
