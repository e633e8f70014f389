"""``evaltool report`` over damaged run folders (summary.json, manifest.json) and reference files."""

from __future__ import annotations

import json

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli


def _summary(d):
    return json.loads((d / "summary.json").read_text())


def test_a_sound_folder_reports_exact_numbers(run_folder, capsys):
    s = _summary(run_folder)
    code, out, err = run_cli(capsys, "report", run_folder, "--format", "csv", "--metrics", "sr,ne")
    assert code == 0, err
    row = out.splitlines()[1].split(",")
    assert row[:4] == ["agent", "6", repr(s["metrics"]["sr"]), repr(s["metrics"]["ne"])]


SUMMARY_CASES = {
    "rate-above-one": (lambda s: s["metrics"].__setitem__("sr", 7.5), "metrics.sr = 7.5", "fraction in [0, 1]"),
    "rate-negative": (lambda s: s["metrics"].__setitem__("spl", -0.1), "metrics.spl = -0.1"),
    "metric-text": (lambda s: s["metrics"].__setitem__("ne", "1.2 m"), "metrics.ne = '1.2 m'"),
    "metric-boolean": (lambda s: s["metrics"].__setitem__("osr", True), "metrics.osr = True"),
    "metrics-not-object": (lambda s: s.__setitem__("metrics", [0.5]), "not a score summary"),
    "ci-not-pair": (lambda s: s["ci95"].__setitem__("sr", 0.5), "ci95.sr = 0.5"),
    "ci-text": (lambda s: s["ci95"].__setitem__("sr", ["a", "b"]), "ci95.sr"),
    "episodes-text": (lambda s: s.__setitem__("episodes", "six"), "episodes = 'six'"),
    "episodes-negative": (lambda s: s.__setitem__("episodes", -6), "episodes = -6"),
    "dtw-not-text": (lambda s: s.__setitem__("dtw", 3), "dtw = 3"),
}


@pytest.mark.parametrize("case", sorted(SUMMARY_CASES))
def test_malformed_summary(case, run_folder, tmp_path, capsys):
    mutate, *needles = SUMMARY_CASES[case]
    s = _summary(run_folder)
    mutate(s)
    (run_folder / "summary.json").write_text(json.dumps(s))
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "report", run_folder)
    assert_error(code, err, run_folder / "summary.json", *needles)
    assert out == ""
    guard.check()


def test_truncated_summary(run_folder, capsys):
    text = (run_folder / "summary.json").read_text()
    (run_folder / "summary.json").write_text(text[: len(text) // 2])
    code, _, err = run_cli(capsys, "report", run_folder)
    assert_error(code, err, run_folder / "summary.json", "invalid JSON", "truncated")


def test_summary_is_a_folder(run_folder, capsys):
    (run_folder / "summary.json").unlink()
    (run_folder / "summary.json").mkdir()
    code, _, err = run_cli(capsys, "report", run_folder)
    assert_error(code, err, run_folder, "summary.json")


def test_folder_without_summary(tmp_path, capsys):
    code, _, err = run_cli(capsys, "report", tmp_path)
    assert_error(code, err, tmp_path, "no summary.json")


def test_manifest_not_an_object(run_folder, capsys):
    (run_folder / "manifest.json").write_text("[1, 2]")
    code, _, err = run_cli(capsys, "report", run_folder)
    assert_error(code, err, run_folder / "manifest.json", "not a run manifest")


def test_label_field_missing(run_folder, capsys):
    code, _, err = run_cli(capsys, "report", run_folder, "--label", "config.policy")
    assert_error(code, err, run_folder / "manifest.json", "no field 'config.policy'")


def test_unknown_metric_name(run_folder, capsys):
    code, _, err = run_cli(capsys, "report", run_folder, "--metrics", "sr,succes")
    assert_error(code, err, "succes")


REFERENCE_CASES = {
    "boolean-value": ("source: paper\nrows: {agent: {sr: true}}\n", "found True"),
    "nan-metres": ("source: paper\nrows: {agent: {ne: .nan}}\n", "found nan"),
    "percent-rate": ("source: paper\nrows: {agent: {sr: 45}}\n", "rates as fractions"),
    "syntax-error": ("source: paper\nrows: {agent: [\n", "invalid YAML at line"),
    "no-source": ("rows: {agent: {sr: 0.4}}\n", "expected {source"),
}


@pytest.mark.parametrize("case", sorted(REFERENCE_CASES))
def test_malformed_reference_file(case, run_folder, tmp_path, capsys):
    text, needle = REFERENCE_CASES[case]
    ref = tmp_path / "paper.yaml"
    ref.write_text(text)
    code, _, err = run_cli(capsys, "report", run_folder, "--reference", ref)
    assert_error(code, err, ref, needle)
