"""``evaltool regress`` with a malformed baseline, a baseline of another table set or schema, and
``--update`` aimed at a file evaltool did not write: one line, exit 2, nothing written."""

from __future__ import annotations

import json
import math

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.reports.fake_runs import fake_run


@pytest.fixture
def gate(tmp_path, capsys):
    """Two runs of table t, and their valid baseline."""
    runs = [fake_run(tmp_path / "runs" / "a", [1, 1, 0], rows_label="t/a"),
            fake_run(tmp_path / "runs" / "b", [1, 0, 0], rows_label="t/b", policy_config={"candidate_set": "local"})]
    base = tmp_path / "baseline.json"
    code, _, err = run_cli(capsys, "regress", "--baseline", base, "--update", *runs)
    assert code == 0, err
    return base, runs


def _first(doc):
    return next(iter(doc["runs"].values()))


def _episode(doc, eid="1"):
    return _first(doc)["episodes"][eid]


BASELINE_CASES = {
    "tolerance-nan": (lambda d: d["tolerances"].__setitem__("spl", math.nan), "tolerances.spl = nan", "finite"),
    "tolerance-inf": (lambda d: d["tolerances"].__setitem__("ne", math.inf), "tolerances.ne = inf", "finite"),
    "tolerance-negative": (lambda d: d["tolerances"].__setitem__("ne", -0.5), "tolerances.ne = -0.5", ">= 0"),
    "tolerance-text": (lambda d: d["tolerances"].__setitem__("ndtw", "0.05"), "tolerances.ndtw = '0.05'"),
    "tolerance-boolean": (lambda d: d["tolerances"].__setitem__("spl", True), "tolerances.spl = True"),
    "tolerance-rate-one": (lambda d: d["tolerances"].__setitem__("sr", 1.0), "tolerances.sr = 1.0", "below 1"),
    "tolerance-missing": (lambda d: d["tolerances"].pop("sr"), "tolerances.sr is missing"),
    "tolerances-not-object": (lambda d: d.__setitem__("tolerances", [0.1]), "tolerances = [0.1]"),
    "tolerance-unknown-metric": (lambda d: d["tolerances"].__setitem__("succes", 0.0), "tolerances.succes"),
    "metrics-empty-object": (lambda d: d.__setitem__("metrics", {}), "metrics = {}", "non-empty list"),
    "metrics-empty-list": (lambda d: d.__setitem__("metrics", []), "metrics = []"),
    "metrics-without-sr": (lambda d: (d["metrics"].remove("sr"), d["tolerances"].pop("sr")), "sr is missing"),
    "metrics-unknown": (lambda d: d["metrics"].append("spll"), "'spll' is not a gated metric", "valid: sr"),
    "runs-empty": (lambda d: d.__setitem__("runs", {}), "runs = {}", "at least one run"),
    "runs-not-object": (lambda d: d.__setitem__("runs", []), "runs = []"),
    "episode-without-sr": (lambda d: _episode(d).pop("sr"), "episodes[1]: sr is missing"),
    "sr-negative": (lambda d: _episode(d).__setitem__("sr", -5.0), "episodes[1].sr = -5.0", "0 or 1"),
    "sr-half": (lambda d: _episode(d).__setitem__("sr", 0.5), "episodes[1].sr = 0.5"),
    "sr-null": (lambda d: _episode(d).__setitem__("sr", None), "episodes[1].sr = null"),
    "spl-percent": (lambda d: _episode(d, "2").__setitem__("spl", 80.0), "episodes[2].spl = 80.0", "fraction"),
    "ne-negative": (lambda d: _episode(d).__setitem__("ne", -1.0), "episodes[1].ne = -1.0", ">= 0 m"),
    "ne-infinite": (lambda d: _episode(d).__setitem__("ne", math.inf), "episodes[1].ne = inf"),
    "episodes-empty": (lambda d: _first(d).__setitem__("episodes", {}), "episodes = {}"),
    "run-metrics-without-sr": (lambda d: _first(d).__setitem__("metrics", ["spl"]), "metrics = ['spl']"),
    "rows-not-list": (lambda d: _first(d).__setitem__("rows", 5), ".rows = 5", "list of row names"),
    "rows-of-numbers": (lambda d: _first(d).__setitem__("rows", [1, 2]), ".rows = [1, 2]"),
    "run-not-object": (lambda d: d["runs"].__setitem__(next(iter(d["runs"])), [1]), "expected an object"),
    "split-not-text": (lambda d: _first(d).__setitem__("split", 3), ".split = 3"),
    "episode-not-object": (lambda d: _first(d)["episodes"].__setitem__("1", 1.0), "episodes[1] = 1.0"),
    "tables-not-list": (lambda d: d.__setitem__("tables", "t"), "tables = 't'"),
    "success-distance-zero": (lambda d: _first(d).__setitem__("success_distance", 0), "success_distance = 0"),
    "old-schema": (lambda d: d.__setitem__("schema", 1), "baseline schema 1", "make baseline"),
    "future-schema": (lambda d: d.__setitem__("schema", 3), "baseline schema 3"),
    "another-results-version": (lambda d: d.__setitem__("results_version", 1), "results version 1", "make baseline"),
    "wrong-kind": (lambda d: d.__setitem__("kind", "evaltool.run"), "not an evaltool baseline"),
    "row-of-another-table": (lambda d: _first(d)["rows"].append("other/x"), "not among the baseline's tables"),
}


@pytest.mark.bad_input("gate", "regress")
@pytest.mark.parametrize("case", sorted(BASELINE_CASES))
def test_malformed_baseline(case, gate, tmp_path, capsys):
    base, runs = gate
    mutate, *needles = BASELINE_CASES[case]
    doc = json.loads(base.read_text())
    mutate(doc)
    base.write_text(json.dumps(doc))  # NaN / Infinity as Python's json writes them
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "regress", "--baseline", base, *runs)
    assert_error(code, err, base, *needles)
    assert out == ""
    guard.check()


@pytest.mark.bad_input("gate", "regress")
@pytest.mark.parametrize("text, needle", [("{", "invalid JSON at line 1"), ("", "invalid JSON"),
                                          ("[1, 2]", "not an evaltool baseline"),
                                          ('{"kind": "evaltool.baseline", "kind": "x"}', "duplicate key 'kind'")])
def test_unreadable_baseline(text, needle, gate, tmp_path, capsys):
    base, runs = gate
    base.write_text(text)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "regress", "--baseline", base, *runs)
    assert_error(code, err, base, needle)
    guard.check()


@pytest.mark.bad_input("gate", "regress")
def test_baseline_is_a_folder_or_absent(gate, tmp_path, capsys):
    _, runs = gate
    (tmp_path / "dir.json").mkdir()
    code, _, err = run_cli(capsys, "regress", "--baseline", tmp_path / "dir.json", *runs)
    assert_error(code, err, tmp_path / "dir.json", "is a folder")
    code, _, err = run_cli(capsys, "regress", "--baseline", tmp_path / "none.json", *runs)
    assert_error(code, err, tmp_path / "none.json", "no baseline file", "--update")


@pytest.mark.bad_input("gate", "regress")
def test_runs_of_another_table_set(gate, tmp_path, capsys):
    base, runs = gate
    other = fake_run(tmp_path / "runs" / "c", [1, 1, 0], rows_label="u/c")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "regress", "--baseline", base, *runs, other)
    assert_error(code, err, base, "another table set", "it covers t", "runs of tables not in it: u", "make baseline")
    guard.check()


@pytest.mark.bad_input("gate", "regress")
def test_a_run_lacking_baseline_episodes(gate, tmp_path, capsys):
    base, runs = gate
    rows = runs[0] / "per_episode.jsonl"
    rows.write_text("".join(rows.read_text().splitlines(keepends=True)[:2]))
    code, _, err = run_cli(capsys, "regress", "--baseline", base, *runs)
    assert_error(code, err, runs[0], "lacks 1 of the baseline's 3 episodes", "e.g. 3")


@pytest.mark.bad_input("gate", "regress")
def test_a_run_given_twice(gate, capsys):
    base, runs = gate
    code, _, err = run_cli(capsys, "regress", "--baseline", base, *runs, runs[0])
    assert_error(code, err, runs[0], "given twice")


@pytest.mark.bad_input("gate", "regress")
def test_update_refuses_a_runs_own_summary(gate, tmp_path, capsys):
    """--update used to replace whatever --baseline named: a run's summary.json (the run then unreadable)."""
    _, runs = gate
    summary = runs[0] / "summary.json"
    summary.write_text(json.dumps({"metrics": {"sr": 0.67}, "ci95": {}, "episodes": 3}))
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "regress", "--baseline", summary, "--update", *runs)
    assert_error(code, err, summary, "inside the run folder")
    guard.check()


@pytest.mark.bad_input("gate", "regress")
def test_update_refuses_a_new_file_inside_a_run_folder(gate, tmp_path, capsys):
    _, runs = gate
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "regress", "--baseline", runs[1] / "sub" / "baseline.json", "--update", *runs)
    assert_error(code, err, "inside the run folder")
    guard.check()


@pytest.mark.bad_input("gate", "regress")
@pytest.mark.parametrize("content", ['{"results": [1, 2, 3]}', "notes, not JSON\n", '{"kind": "evaltool.run"}', ""])
def test_update_refuses_a_file_it_did_not_write(content, gate, tmp_path, capsys):
    _, runs = gate
    mine = tmp_path / "mine.json"
    mine.write_text(content)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "regress", "--baseline", mine, "--update", *runs)
    assert_error(code, err, mine, "not an evaltool baseline", "another path")
    guard.check()


def test_update_replaces_a_baseline_even_an_old_one(gate, capsys):
    base, runs = gate
    doc = json.loads(base.read_text())
    doc["schema"] = 1
    base.write_text(json.dumps(doc))
    code, out, err = run_cli(capsys, "regress", "--baseline", base, "--update", *runs)
    assert code == 0, err
    assert json.loads(base.read_text())["schema"] == 2 and "2 runs, 6 episodes; tables t" in out


@pytest.mark.bad_input("gate", "regress")
def test_update_of_a_run_without_successes(gate, tmp_path, capsys):
    _, runs = gate
    rows = runs[0] / "per_episode.jsonl"
    rows.write_text("".join(json.dumps({k: v for k, v in json.loads(x).items() if k != "sr"}) + "\n"
                            for x in rows.read_text().splitlines()))
    code, _, err = run_cli(capsys, "regress", "--baseline", tmp_path / "new.json", "--update", *runs)
    assert_error(code, err, runs[0], "no episode records sr")
    assert not (tmp_path / "new.json").exists()


@pytest.mark.bad_input("gate", "regress")
def test_update_with_bad_tolerances_in_the_baseline_it_replaces(gate, capsys):
    base, runs = gate
    doc = json.loads(base.read_text())
    doc["tolerances"]["spl"] = -1
    base.write_text(json.dumps(doc))
    before = base.read_text()
    code, _, err = run_cli(capsys, "regress", "--baseline", base, "--update", *runs)
    assert_error(code, err, base, "tolerances.spl = -1")
    assert base.read_text() == before


@pytest.mark.bad_input("gate", "regress")
@pytest.mark.parametrize("content, needle", [(b"\xff\xfe\x00binary", "cannot read the list of run folders"),
                                             (b"\n  \n", "the list of run folders is empty")])
def test_a_bad_list_of_run_folders(content, needle, gate, tmp_path, capsys):
    base, _ = gate
    lst = tmp_path / "run_dirs.txt"
    lst.write_bytes(content)
    code, _, err = run_cli(capsys, "regress", "--baseline", base, f"@{lst}")
    assert_error(code, err, lst, needle)


@pytest.mark.bad_input("gate", "regress")
def test_a_listed_run_folder_that_does_not_exist(gate, tmp_path, capsys):
    base, runs = gate
    code, _, err = run_cli(capsys, "regress", "--baseline", base, runs[0], tmp_path / "gone")
    assert_error(code, err, tmp_path / "gone")
