"""Benchmark sizes (``--size``) on hostile input: unknown sizes, sizes that reach a held-out split
(malformed ``sizes`` in a manifest: test_datasets_run.MANIFEST_CASES), a size asked of a real benchmark, a size that is not built; and the
run identity: a run at one size never resumes a run folder of another."""

from __future__ import annotations

import json

import pytest
import yaml

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.runs.bench import MANIFEST, build_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """(manifest dir, datasets root) of the built tiny benchmark (one scene, four episodes)."""
    mdir, out, _ = build_tiny(tmp_path_factory.mktemp("tiny-size"))
    return mdir, out


def _manifest(tmp_path, sizes=None, test_seeds=None):
    d = tmp_path / "manifests"
    d.mkdir(exist_ok=True)
    doc = yaml.safe_load(MANIFEST)
    if test_seeds is not None:
        doc["splits"]["test"] = {**doc["splits"]["val_unseen"], "seeds": test_seeds}
    if sizes is not None:
        doc["sizes"] = sizes
    (d / "test-tiny.yaml").write_text(yaml.safe_dump(doc))
    return d, d / "test-tiny.yaml"


@pytest.mark.bad_input("inputs", "datasets")
def test_a_named_size_reaching_a_held_out_split_is_refused(tmp_path, capsys):
    mdir, path = _manifest(tmp_path, {"big": {"val_unseen": {"scenes": 6, "episodes_per_scene": 3}, "test": {"scenes": 2, "episodes_per_scene": 3}}}, test_seeds=[1005, 1006])
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "list")
    # the splits in file order (test first): test at size big, [1005, 1007), meets val_unseen's [1000, 1006)
    assert_error(code, err, path, "size big: split test's seeds [1005, 1007) overlap split val_unseen's [1000, 1006) "
                                  "at size big", "disjoint scenes")


@pytest.mark.bad_input("inputs", "datasets")
@pytest.mark.parametrize("size", ["huge", "0x5", "5x", "5X5", "-3x2", "default/x"])
@pytest.mark.parametrize("action", ["build", "list"])
def test_unknown_size(size, action, tiny, tmp_path, capsys):
    mdir, out = tiny
    guard = Unchanged(tmp_path, out)
    code, stdout, err = run_cli(capsys, "datasets", "--manifests", mdir, action, "--out", out, f"--size={size}")
    assert_error(code, err, mdir / "test-tiny.yaml", f"unknown size {size!r} of benchmark test-tiny: expected default "
                                                     "or SCENESxEPISODES (e.g. 40x15)")
    assert stdout.count("\n") <= 2  # list: at most its two header lines before the refusal
    guard.check()


@pytest.mark.bad_input("inputs", "datasets")
def test_a_custom_size_reaching_a_held_out_split_is_refused(tmp_path, capsys):
    mdir, path = _manifest(tmp_path, test_seeds=[1003, 1004])
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--size", "4x2", "--out", tmp_path / "b")
    assert_error(code, err, path, "size 4x2: split test's seeds [1003, 1007) overlap split val_unseen's [1000, 1004) at size 4x2")
    guard.check()


def _ablate(tiny, tmp_path, *extra):
    mdir, out = tiny
    table = tmp_path / "t.yaml"
    table.write_text("table: t\ntitle: T\nbase: {policy: reference}\n"
                     "splits: [{benchmark: test-tiny, split: val_unseen, metrics: [sr]}]\n"
                     "default: ref\nrows:\n  - {name: ref}\n")
    return ["ablate", table, "--out", tmp_path / "o", "--manifest-dir", mdir, "--datasets-root", out, "--quiet",
            "--no-examples", *extra]


@pytest.mark.bad_input("inputs", "ablate")
def test_ablate_at_a_size_that_is_not_built(tiny, tmp_path, capsys):
    argv = _ablate(tiny, tmp_path, "--size", "1x2", "--no-build")
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *argv)
    assert_error(code, err, "split test-tiny/val_unseen at size 1x2 is not built under",
                 "`evaltool datasets build --benchmark test-tiny --split val_unseen --size 1x2 --out ")
    assert not (tmp_path / "o").exists()
    guard.check()


@pytest.mark.bad_input("inputs", "ablate")
@pytest.mark.parametrize("build", [True, False])
def test_ablate_at_an_unknown_size(build, tiny, tmp_path, capsys):
    argv = _ablate(tiny, tmp_path, "--size", "large", *([] if build else ["--no-build"]))
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *argv)
    assert_error(code, err, "unknown size 'large' of benchmark test-tiny")
    assert not (tmp_path / "o").exists()
    guard.check()


def _run(tiny, tmp_path, *extra):
    mdir, out = tiny
    return ["run", "--benchmark", "test-tiny", "--manifests", mdir, "--datasets-root", out, "--quiet", *extra]


@pytest.mark.bad_input("inputs", "run")
def test_run_at_an_unknown_size(tiny, tmp_path, capsys):
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_run(tiny, tmp_path, "--size", "big", "--out", tmp_path / "r"))
    assert_error(code, err, "unknown size 'big' of benchmark test-tiny")
    assert not (tmp_path / "r").exists()
    guard.check()


@pytest.mark.bad_input("inputs", "run")
def test_a_size_of_a_real_benchmark_conflicts(tmp_path, capsys):
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--benchmark", "r2r-ce", "--scenes-dir", tmp_path, "--size", "large",
                           "--out", tmp_path / "r", "--quiet")
    assert_error(code, err, "size = 'large': sizes are for the generated benchmarks; r2r-ce is its VLN-CE files as they are")
    guard.check()


@pytest.mark.bad_input("inputs", "run")
def test_a_size_in_a_run_config_must_be_text(tiny, tmp_path, capsys):
    cfg = tmp_path / "run.yaml"
    cfg.write_text("size: 40\n")
    guard = Unchanged(tmp_path, tiny[1])
    code, _, err = run_cli(capsys, *_run(tiny, tmp_path, "--config", cfg, "--out", tmp_path / "r"))
    assert_error(code, err, cfg, "size")
    guard.check()


@pytest.mark.bad_input("inputs", "run")
def test_a_run_at_another_size_never_resumes_the_folder(tiny, tmp_path, capsys):
    folder = tmp_path / "r"
    code, _, err = run_cli(capsys, *_run(tiny, tmp_path, "--size", "1x2", "--limit", "1", "--out", folder))
    assert code == 0, err
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["dataset"]["size"] == "1x2" and ":val_unseen@1000-1001x2:" in manifest["dataset"]["cache_key"]
    assert manifest["dataset"]["episodes_file"].endswith("test-tiny/sizes/1x2/val_unseen/val_unseen.json.gz")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_run(tiny, tmp_path, "--limit", "1", "--out", folder, "--resume"))
    assert_error(code, err, folder, "holds a run of another config", "--resume continues only the same config")
    guard.check()
