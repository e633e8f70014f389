"""Names that become paths (table ids, benchmark and split names, row names, episode ids in log file
names) are plain names: anything else is one line naming the file and key, exit 2, before any file is
written (``Unchanged``)."""

from __future__ import annotations

import pytest
import yaml

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.runs.bench import MANIFEST

#: (value, what the message says about it)
BAD_NAMES = {
    "parent": ("../evil", "holds a path separator"),
    "parent-only": ("..", "starts with a dot"),
    "absolute": ("/tmp/evil", "holds a path separator"),
    "backslash": ("a\\b", "holds a path separator"),
    "hidden": (".hidden", "starts with a dot"),
    "empty": ("", "is empty"),
    "nul": ("a\x00b", "holds a NUL character"),
    "newline": ("a\nb", "holds a control character"),
    "padded": (" name", "starts or ends with white space"),
    "too-long": ("n" * 129, "is longer than 128 bytes"),
    "number": (7, "is int, not text (quote it)"),
}

TABLE = {
    "table": "tiny", "title": "Tiny", "base": {"policy": "reference"}, "default": "ref",
    "splits": [{"benchmark": "test-tiny", "split": "val_unseen", "metrics": ["sr"]}],
    "rows": [{"name": "ref"}, {"name": "other", "run": {"max_steps": 60}}],
}


def _table(tmp_path, key, value):
    doc = yaml.safe_load(yaml.safe_dump(TABLE))
    if key == "table":
        doc["table"] = value
    elif key in ("benchmark", "split"):
        doc["splits"][0][key] = value
    else:
        doc["rows"][1]["name"] = value
    path = tmp_path / "table.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=False))
    return path


ABLATE_KEYS = {"table": "table", "benchmark": "splits[0].benchmark", "split": "splits[0].split", "row": "rows[1].name"}
ABLATE_CASES = [(k, n) for k in ABLATE_KEYS for n in ("parent", "absolute", "hidden", "empty", "nul")] + [
    ("table", "parent-only"), ("table", "backslash"), ("table", "newline"), ("table", "too-long"), ("table", "number"),
    ("row", "padded"), ("row", "parent-only")]


@pytest.mark.bad_input("names", "ablate")
@pytest.mark.parametrize("key, case", ABLATE_CASES, ids=[f"{k}-{c}" for k, c in ABLATE_CASES])
def test_ablate_names_are_plain(key, case, tmp_path, capsys):
    value, why = BAD_NAMES[case]
    table = _table(tmp_path, key, value)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "ablate", table, "--out", tmp_path / "out", "--quiet", "--jobs", "1")
    assert_error(code, err, table, f"{ABLATE_KEYS[key]} = {value!r}", why, "must be a plain name")
    guard.check()


def _manifest(tmp_path, mutate):
    d = tmp_path / "manifests"
    d.mkdir()
    doc = yaml.safe_load(MANIFEST)
    mutate(doc)
    (d / "test-tiny.yaml").write_text(yaml.safe_dump(doc))
    return d, d / "test-tiny.yaml"


MANIFEST_CASES = {
    "name-parent": (lambda d: d.__setitem__("name", "../evil"), "name = '../evil'"),
    "name-absolute": (lambda d: d.__setitem__("name", "/tmp/evil"), "name = '/tmp/evil'"),
    "name-hidden": (lambda d: d.__setitem__("name", ".cache"), "name = '.cache'"),
    "split-parent": (lambda d: d.__setitem__("splits", {"../../val": d["splits"]["val_unseen"]}), "split name = '../../val'"),
    "split-dot": (lambda d: d.__setitem__("splits", {".": d["splits"]["val_unseen"]}), "split name = '.'"),
}


@pytest.mark.bad_input("names", "datasets")
@pytest.mark.parametrize("action", ["build", "list"])
@pytest.mark.parametrize("case", sorted(MANIFEST_CASES))
def test_manifest_names_are_plain(case, action, tmp_path, capsys):
    mutate, needle = MANIFEST_CASES[case]
    mdir, path = _manifest(tmp_path, mutate)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, action, "--out", tmp_path / "build")
    assert_error(code, err, path, needle, "must be a plain name")
    assert not (tmp_path / "build").exists()
    guard.check()


RUN_CASES = {
    "benchmark-in-config": ("benchmark: ../../evil\n", [], "benchmark = '../../evil'", True),
    "split-in-config": ("split: /tmp/evil\n", [], "split = '/tmp/evil'", True),
    "split-flag": ("", ["--split", "a/b"], "--split = 'a/b'", False),
    "benchmark-flag": ("", ["--benchmark", ".."], "--benchmark = '..'", False),
}


@pytest.mark.bad_input("names", "run")
@pytest.mark.parametrize("case", sorted(RUN_CASES))
def test_run_benchmark_and_split_are_plain(case, tmp_path, capsys):
    text, flags, needle, names_file = RUN_CASES[case]
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"bootstrap: 10\n{text}")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", *flags)  # no --out: the default names a folder
    line = assert_error(code, err, needle, "must be a plain name")
    assert (str(cfg) in line) == names_file
    guard.check()


@pytest.mark.bad_input("names", "import")
@pytest.mark.parametrize("episode_id", ["../evil", "/abs", ".hidden", ""])
def test_import_episode_id_is_plain(episode_id, shared_data, tmp_path, capsys):
    src = shared_data / "logs" / "tf_example.bag"
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "import", src, "--profile", "nav2", "--instruction", "go", "-o", tmp_path / "o.mcap",
                           "--episode-id", episode_id)
    assert_error(code, err, f"--episode-id = {episode_id!r}", "must be a plain name")
    guard.check()


@pytest.mark.bad_input("names", "library")
@pytest.mark.parametrize("episode_id", ["../../evil", "/tmp/x", "a/b", ".."])
def test_episode_ids_that_name_logs_are_plain(episode_id, tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.runs.folder import RunFolder, check_log_names

    episodes = tmp_path / "val_unseen.json"
    with pytest.raises(ConfigError, match="must be a plain name") as exc:
        check_log_names(["1", episode_id], path=episodes)
    assert str(episodes) in exc.value.format() and f"episode_id = {episode_id!r}" in exc.value.format()
    guard = Unchanged(tmp_path)
    with pytest.raises(ConfigError, match="must be a plain name"):
        RunFolder(tmp_path / "run", logs=[episode_id])
    guard.check()


def test_plain_names_pass():
    from evaltool.io.outputs import plain_name_problem

    for name in ("val_unseen", "gen-r2r", "+ progress tracking", "sparsenav, oracle decisions", "VLM-only (coarse)",
                 "frontier+front+sides", "12345", "n" * 128, "a..b"):
        assert plain_name_problem(name) is None, name


@pytest.mark.bad_input("outputs", "datasets")
def test_a_benchmark_folder_that_would_be_its_own_manifest(tmp_path, capsys):
    mdir, path = _manifest(tmp_path, lambda d: d.__setitem__("name", "test-tiny.yaml"))
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", mdir)
    assert_error(code, err, path, "benchmark 'test-tiny.yaml' folder is also an input")
    guard.check()
