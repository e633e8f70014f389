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


# --- intervals: never a point labelled as a 95% CI --------------------------------------------------

@pytest.fixture
def zero_resample_run(files, tmp_path, capsys):
    """A run folder as the ablation runner writes it: summary.json scored with 0 resamples (its ci95
    entries are points) beside the run's per_episode.jsonl."""
    d = tmp_path / "runs" / "ablation-row"
    d.mkdir(parents=True)
    code, out, err = run_cli(capsys, *files.score_args("--format", "json", "--per-episode", str(d / "per_episode.jsonl")),
                             "--bootstrap", "0")
    assert code == 0, err
    (d / "summary.json").write_text(out)
    assert json.loads(out)["bootstrap"]["resamples"] == 0
    return d


def _per_episode(d, metric):
    return [json.loads(x)[metric] for x in (d / "per_episode.jsonl").read_text().splitlines()]


@pytest.mark.bad_input("gate", "report")
def test_zero_resample_summary_gets_intervals_from_its_per_episode_rows(zero_resample_run, capsys):
    from evaltool.reports.stats import bootstrap_ci

    d = zero_resample_run
    s = _summary(d)
    assert s["ci95"]["ne"][0] == s["ci95"]["ne"][1]  # the point the report used to print as a CI
    code, out, err = run_cli(capsys, "report", d, "--format", "csv", "--metrics", "ne,spl")
    assert code == 0, err
    head, row = (x.split(",") for x in out.splitlines()[:2])
    got = dict(zip(head, row, strict=True))
    for m in ("ne", "spl"):
        lo, hi = bootstrap_ci(_per_episode(d, m), n_boot=2000, seed=0)
        assert (float(got[f"{m}_ci95_lo"]), float(got[f"{m}_ci95_hi"])) == (lo, hi) and lo < hi
    code, out, _ = run_cli(capsys, "report", d, "--format", "md", "--metrics", "ne")
    assert "bootstrapped from per_episode.jsonl (2000 resamples, seed 0; the summary has none) for ablation-row" in out
    lo, hi = bootstrap_ci(_per_episode(d, "ne"), n_boot=2000, seed=0)
    assert f"| {s['metrics']['ne']:.2f} [{lo:.2f}, {hi:.2f}] |" in out


@pytest.mark.bad_input("gate", "report")
def test_zero_resample_summary_without_rows_prints_no_interval(zero_resample_run, capsys):
    d = zero_resample_run
    (d / "per_episode.jsonl").unlink()
    s = _summary(d)
    for fmt in ("md", "table", "tex"):
        code, out, err = run_cli(capsys, "report", d, "--format", fmt, "--metrics", "sr,ne")
        assert code == 0, err
        assert "[" not in out.split("distance")[0] and f"{s['metrics']['ne']:.2f}" in out
        assert "no interval (0 resamples or fewer than 2 episodes" in out and "ablation-row" in out
    code, out, _ = run_cli(capsys, "report", d, "--format", "csv", "--metrics", "ne")
    assert out.splitlines()[1] == f"ablation-row,6,{s['metrics']['ne']!r},,,"  # no interval; no stand-ins (last column)


@pytest.mark.bad_input("gate", "report")
def test_rows_that_do_not_reproduce_the_summary_give_no_interval(zero_resample_run, capsys):
    d = zero_resample_run
    rows = [json.loads(x) for x in (d / "per_episode.jsonl").read_text().splitlines()]
    rows[0]["ne"] += 1.0  # the rows are not the ones the summary was computed from
    (d / "per_episode.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    code, out, err = run_cli(capsys, "report", d, "--format", "csv", "--metrics", "ne,sr")
    assert code == 0, err
    got = dict(zip(*(x.split(",") for x in out.splitlines()[:2]), strict=True))
    assert got["ne_ci95_lo"] == got["ne_ci95_hi"] == "" and got["sr_ci95_lo"] != ""


@pytest.mark.bad_input("gate", "report")
def test_a_one_episode_summary_has_no_interval(run_folder, capsys):
    s = _summary(run_folder)
    s["episodes"], s["excluded"] = 1, {}
    s["ci95"] = {k: [v, v] for k, v in s["metrics"].items() if v is not None}
    (run_folder / "summary.json").write_text(json.dumps(s))
    code, out, err = run_cli(capsys, "report", run_folder, "--format", "md", "--metrics", "sr,ne")
    assert code == 0, err
    assert "[" not in out.splitlines()[2] and "no interval" in out


@pytest.mark.bad_input("gate", "report")
@pytest.mark.parametrize("n", ["0", "-5", "100001"])
def test_report_bootstrap_out_of_range(n, run_folder, capsys):
    code, out, err = run_cli(capsys, "report", run_folder, "--bootstrap", n)
    assert_error(code, err, f"--bootstrap {n}", "expected 1 to 100000")
    assert out == ""
