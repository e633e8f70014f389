"""``evaltool datasets`` and ``evaltool run`` with hostile manifests, build folders and run configs,
on the tiny generated benchmark the run tests use (one apartment, four episodes, built in seconds)."""

from __future__ import annotations

import json
import shutil

import pytest
import yaml

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.runs.bench import MANIFEST, build_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(manifest dir, datasets root) of the built tiny benchmark (shared; tests copy before changing)."""
    mdir, out, _ = build_tiny(tmp_path_factory.mktemp("tiny"))
    return mdir, out


@pytest.fixture
def tiny_copy(tiny, tmp_path):
    mdir, out = tiny
    shutil.copytree(mdir, tmp_path / "manifests")
    shutil.copytree(out, tmp_path / "build")
    return tmp_path / "manifests", tmp_path / "build"


def _manifest(tmp_path, mutate=None, text=None):
    d = tmp_path / "manifests"
    d.mkdir(exist_ok=True)
    doc = yaml.safe_load(MANIFEST)
    if mutate:
        mutate(doc)
    (d / "test-tiny.yaml").write_text(text if text is not None else yaml.safe_dump(doc))
    return d, d / "test-tiny.yaml"


def _split(doc):
    return doc["splits"]["val_unseen"]


MANIFEST_CASES = {
    "episodes-per-scene-text": (lambda d: _split(d).__setitem__("episodes_per_scene", "four"), "split val_unseen",
                                "episodes_per_scene must be an integer"),
    "episodes-per-scene-float": (lambda d: _split(d).__setitem__("episodes_per_scene", 2.5), "episodes_per_scene must be an integer"),
    "default-text": (lambda d: _split(d).__setitem__("default", "no"), "default must be true or false"),
    "seeds-boolean": (lambda d: _split(d).__setitem__("seeds", [True, 5]), "seeds entry must be an integer"),
    "geodesic-nan": (lambda d: _split(d).__setitem__("geodesic_range", [float("nan"), 7.0]), "geodesic_range entry must be a finite"),
    "geodesic-negative": (lambda d: _split(d).__setitem__("geodesic_range", [-4.0, 7.0]), "geodesic_range"),
    "attempts-zero": (lambda d: _split(d).__setitem__("max_attempts_per_episode", 0), "max_attempts_per_episode must be >= 1"),
    "layout-wrong-type": (lambda d: d["layout"].__setitem__("min_rooms", "four"), "layout.min_rooms"),
    "layout-not-mapping": (lambda d: d.__setitem__("layout", [1, 2]), "layout must be a mapping"),
    "name-not-text": (lambda d: d.__setitem__("name", ["a"]), "name must be text"),
    "unknown-key": (lambda d: d.__setitem__("splts", {}), "unknown manifest keys ['splts']"),
    "style-unknown": (lambda d: d.__setitem__("style", "touchdown"), "style must be one of"),
    "splits-empty": (lambda d: d.__setitem__("splits", {}), "splits must be a non-empty mapping"),
    "overlapping-seeds": (lambda d: d["splits"].__setitem__("test", {**_split(d), "seeds": [1000, 1002]}), "overlaps split"),
}


def _sizes(sizes):
    return lambda d: d.__setitem__("sizes", sizes)


_SIZE = {"scenes": 2, "episodes_per_scene": 3}
MANIFEST_CASES.update({
    "sizes-not-a-mapping": (_sizes([1, 2]), "sizes must be a mapping"),
    "sizes-split-missing": (_sizes({"big": {}}), "size big", "expected an entry for each split ['val_unseen'], got []"),
    "sizes-unknown-split": (_sizes({"big": {"val_unseen": _SIZE, "tset": _SIZE}}), "size big", "got ['tset', 'val_unseen']"),
    "sizes-reserved-default": (_sizes({"default": {"val_unseen": _SIZE}}), "size default", "is reserved"),
    "sizes-reserved-custom": (_sizes({"3x4": {"val_unseen": _SIZE}}), "size 3x4", "is reserved"),
    "sizes-not-a-plain-name": (_sizes({"../big": {"val_unseen": _SIZE}}), "size name = '../big'"),
    "sizes-scenes-zero": (_sizes({"big": {"val_unseen": {**_SIZE, "scenes": 0}}}), "size big, split val_unseen",
                          "scenes must be an integer >= 1, got 0"),
    "sizes-episodes-boolean": (_sizes({"big": {"val_unseen": {**_SIZE, "episodes_per_scene": True}}}),
                               "episodes_per_scene must be an integer >= 1, got True"),
    "sizes-unknown-key": (_sizes({"big": {"val_unseen": {"scenes": 2, "episodes": 3}}}), "expected {scenes, episodes_per_scene}"),
})


@pytest.mark.bad_input("inputs", "datasets")
@pytest.mark.parametrize("action", ["build", "list"])
@pytest.mark.parametrize("case", sorted(MANIFEST_CASES))
def test_malformed_manifest(case, action, tmp_path, capsys):
    mutate, *needles = MANIFEST_CASES[case]
    mdir, path = _manifest(tmp_path, mutate)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, action, "--out", tmp_path / "build")
    assert_error(code, err, path, *needles)
    guard.check()


def test_manifest_yaml_syntax_error(tmp_path, capsys):
    mdir, path = _manifest(tmp_path, text="name: x\nsplits: {a: [\n")
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "list")
    assert_error(code, err, path, "invalid YAML at line")


def test_manifest_not_a_mapping(tmp_path, capsys):
    mdir, path = _manifest(tmp_path, text="- a\n- b\n")
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "list")
    assert_error(code, err, path, "manifest must be a mapping")


def test_list_on_a_missing_folder_fails(tmp_path, capsys):
    code, out, err = run_cli(capsys, "datasets", "--manifests", tmp_path / "nope", "list")
    assert_error(code, err, tmp_path / "nope", "the manifest folder does not exist")
    assert out == ""


def test_list_on_a_folder_without_manifests_fails(tmp_path, capsys):
    code, _, err = run_cli(capsys, "datasets", "--manifests", tmp_path, "list")
    assert_error(code, err, tmp_path, "no benchmark manifests")


def test_manifests_flag_names_a_file(tmp_path, capsys):
    mdir, path = _manifest(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", path, "list")
    assert_error(code, err, path, "the manifest folder is a file")


def test_build_out_is_a_file(tmp_path, capsys):
    mdir, _ = _manifest(tmp_path)
    target = tmp_path / "build.txt"
    target.write_text("keep me")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", target)
    assert_error(code, err, target, "existing file")
    guard.check()


def test_build_out_is_the_manifest(tmp_path, capsys):
    mdir, path = _manifest(tmp_path)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", path)
    assert_error(code, err, path, "also an input")
    guard.check()


@pytest.mark.parametrize("action", ["build", "list"])
@pytest.mark.parametrize("damage", ["truncated", "not-an-object", "episodes-text"])
def test_corrupt_build_report(damage, action, tiny_copy, tmp_path, capsys):
    mdir, out = tiny_copy
    report = out / "test-tiny" / "val_unseen" / "build_report.json"
    text = report.read_text()
    doc = json.loads(text)
    report.write_text({"truncated": text[: len(text) // 2], "not-an-object": "[]",
                       "episodes-text": json.dumps({**doc, "episodes": "4"})}[damage])
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, action, "--out", out)
    assert_error(code, err, report)
    guard.check()


def test_split_files_without_a_report_are_not_replaced(tiny_copy, tmp_path, capsys):
    mdir, out = tiny_copy
    (out / "test-tiny" / "val_unseen" / "build_report.json").unlink()
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", out)
    assert_error(code, err, out / "test-tiny" / "val_unseen", "--force")
    guard.check()


def test_a_current_build_is_reused_and_listed(tiny_copy, tmp_path, capsys):
    mdir, out = tiny_copy
    guard = Unchanged(tmp_path)
    code, stdout, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", out)
    assert code == 0 and "up to date" in stdout, err
    code, stdout, _ = run_cli(capsys, "datasets", "--manifests", mdir, "list", "--out", out)
    assert code == 0 and "val_unseen" in stdout and "built, 4 episodes" in stdout
    guard.check()


def test_unknown_benchmark_and_split(tmp_path, capsys):
    mdir, path = _manifest(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--benchmark", "gen-r2r")
    assert_error(code, err, "unknown benchmark 'gen-r2r'; defined: test-tiny")
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--benchmark", "test-tiny", "--split", "tset")
    assert_error(code, err, path, "no split 'tset'")


# --- run: every setting checked when the config loads, before any episode -----------------------

def _config(tmp_path, tiny, extra: str):
    mdir, out = tiny
    cfg = tmp_path / "run.yaml"
    bootstrap = "" if extra.startswith("bootstrap:") else "bootstrap: 10\n"  # a key given twice is an error
    cfg.write_text(f"benchmark: test-tiny\nmanifest_dir: {mdir}\ndatasets_root: {out}\n{bootstrap}{extra}")
    return cfg


RUN_CONFIG_CASES = {
    "success-distance-nan": ("success_distance: .nan\n", "success_distance = nan"),
    "success-distance-boolean": ("success_distance: true\n", "success_distance = True"),
    "success-distance-zero": ("success_distance: 0\n", "success_distance = 0.0"),
    "depth-noise-negative-sigma": ("depth_noise: {sigma_base: -0.01}\n", "depth_noise", "sigma_base and sigma_quadratic must be >= 0"),
    "depth-noise-dropout-above-one": ("depth_noise: {dropout: 1.5}\n", "dropout in [0, 1]"),
    "bootstrap-absurd": ("bootstrap: 1000000000\n", "bootstrap = 1000000000"),
    "limit-infinite": ("limit: .inf\n", "limit = inf"),
    "max-steps-zero": ("max_steps: 0\n", "max_steps = 0"),
    "seed-float": ("seed: 1.5\n", "seed = 1.5"),
    "policy-unknown": ("policy: oracle\n", "policy: unknown policy 'oracle'"),
    "policy-config-unknown-key": ("policy_config: {speed: 2}\n", "policy_config.speed"),
    "record-compression": ("record: {compression: gzip}\n", "compression = 'gzip'"),
    "record-depth-encoding": ("record: {depth_encoding: 8UC1}\n", "depth_encoding = '8UC1'"),
    "out-is-a-file": ("out: {file}\n", "out = ", "existing file"),
    "not-a-mapping": ("- a\n", "expected a mapping"),
    "syntax-error": ("policy: [\n", "invalid YAML at line"),
}


@pytest.mark.parametrize("case", sorted(RUN_CONFIG_CASES))
def test_run_config_is_refused_at_load(case, tiny, tmp_path, capsys):
    extra, *needles = RUN_CONFIG_CASES[case]
    other = tmp_path / "notes.txt"
    other.write_text("keep")
    cfg = _config(tmp_path, tiny, extra.replace("{file}", str(other)))
    if case == "not-a-mapping":
        cfg.write_text(extra)
    guard = Unchanged(tmp_path, tiny[1])
    out_flag = [] if case == "out-is-a-file" else ["--out", str(tmp_path / "run-folder")]
    code, out, err = run_cli(capsys, "run", "--config", cfg, "--quiet", *out_flag)
    assert_error(code, err, cfg, *needles)
    assert out == "" and not (tmp_path / "run-folder").exists()
    guard.check()


RUN_FLAG_CASES = {
    "limit-zero": (["--limit", "0"], "limit = 0"),
    "out-is-a-file": (["--out", "{file}"], "--out is an existing file"),
    "out-is-the-config": (["--out", "{cfg}"], "also an input"),
    "unknown-episode": (["--episodes", "999"], "unknown episode ids 999"),
    "candidates-unknown": (["--policy", "sparsenav-oracle", "--candidates", "everything"], "everything"),
}


@pytest.mark.parametrize("case", sorted(RUN_FLAG_CASES))
def test_run_flags_are_refused_before_any_episode(case, tiny, tmp_path, capsys):
    extra, needle = RUN_FLAG_CASES[case]
    cfg = _config(tmp_path, tiny, "")
    other = tmp_path / "notes.txt"
    other.write_text("keep")
    extra = [e.replace("{file}", str(other)).replace("{cfg}", str(cfg)) for e in extra]
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--quiet", *(["--out", str(tmp_path / "r")] if "--out" not in extra else []),
                           *extra)
    assert_error(code, err, needle)
    assert not (tmp_path / "r").exists()
    guard.check()
