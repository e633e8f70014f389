"""The regression gate, episode by episode: identical runs pass; a lost success in any row fails (the
issue's two doctored 3-episode runs among them); a metric worse beyond the file's tolerance fails;
improvements pass with the note; --update writes only over a baseline and keeps its tolerances."""

from __future__ import annotations

import json

import pytest

from evaltool.cli.main import main
from evaltool.reports.regress import DEFAULT_TOLERANCES
from tests.reports.fake_runs import fake_run

ROWS = {"t/default": [1, 1, 1], "t/frontier": [1, 1, 0], "t/local": [1, 0, 0]}


def _runs(tmp_path, rows=None):
    out = []
    for i, (name, srs) in enumerate((rows or ROWS).items()):
        out.append(fake_run(tmp_path / name.replace("/", "_"), srs, rows_label=name,
                            policy_config={"candidate_set": name.split("/")[1]} if i else None))
    return out


def doctor(run, eid: str, **values) -> None:
    """Set per-episode values of one episode of a fake run folder."""
    f = run / "per_episode.jsonl"
    rows = [json.loads(x) for x in f.read_text().splitlines()]
    for r in rows:
        if r["episode_id"] == eid:
            r.update(values)
    f.write_text("".join(json.dumps(r) + "\n" for r in rows))


def _gate(capsys, base, runs) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["regress", "--baseline", str(base), *map(str, runs)])
    return code, capsys.readouterr().out


@pytest.fixture
def gated(tmp_path, capsys):
    runs = _runs(tmp_path)
    base = tmp_path / "baseline.json"
    assert main(["regress", "--baseline", str(base), "--update", *map(str, runs)]) == 0
    capsys.readouterr()
    return base, runs


def test_the_baseline_holds_every_episode_and_the_tolerances(gated):
    base, _ = gated
    doc = json.loads(base.read_text())
    assert doc["schema"] == 2 and doc["tables"] == ["t"] and doc["tolerances"] == DEFAULT_TOLERANCES
    entry = next(e for e in doc["runs"].values() if e["rows"] == ["t/local"])
    assert entry["split"] == "gen-r2r/val_unseen" and entry["metrics"] == ["sr", "spl", "ne", "osr", "ndtw"]
    assert entry["episodes"] == {"1": {"sr": 1.0, "spl": 0.8, "ne": 1.0, "osr": 1.0, "ndtw": 0.5},
                                 "2": {"sr": 0.0, "spl": 0.0, "ne": 5.0, "osr": 1.0, "ndtw": 0.5},
                                 "3": {"sr": 0.0, "spl": 0.0, "ne": 6.0, "osr": 1.0, "ndtw": 0.5}}


def test_identical_runs_pass_and_list_nothing(gated, capsys):
    code, out = _gate(capsys, *gated)
    assert code == 0 and out.splitlines()[-1] == "regression gate: PASS"
    assert not any(x.lstrip().startswith(("FAIL", "MOVED", "BETTER")) for x in out.splitlines())


def test_the_issues_two_doctored_runs_fail(gated, capsys):
    """SR 33.3 -> 0 (every success lost) in one row, 66.7 -> 33.3 in another: both passed the old
    CI-half-width gate at 3 episodes."""
    base, runs = gated
    doctor(runs[2], "1", sr=0.0, spl=0.0)  # t/local: 1 of 3 -> 0 of 3
    doctor(runs[1], "2", sr=0.0, spl=0.0)  # t/frontier: 2 of 3 -> 1 of 3
    code, out = _gate(capsys, base, runs)
    assert code == 1
    fails = [x.strip() for x in out.splitlines() if x.strip().startswith("FAIL ")]
    assert fails == ["FAIL   t/frontier  gen-r2r/val_unseen  episode 2: SR 100.0 -> 0.0 (success lost); "
                     "SPL 80.0 -> 0.0 (-80.0, tolerance 5.0)",
                     "FAIL   t/local  gen-r2r/val_unseen  episode 1: SR 100.0 -> 0.0 (success lost); "
                     "SPL 80.0 -> 0.0 (-80.0, tolerance 5.0)"]
    assert out.splitlines()[-1] == "regression gate: FAIL: 2 episodes regressed (2 successes lost), 0 baseline runs not given"


@pytest.mark.parametrize("row", sorted(ROWS))
def test_a_lost_success_fails_in_any_row(gated, capsys, row):
    base, runs = gated
    doctor(runs[list(ROWS).index(row)], "1", sr=0.0)  # only SR moves: every row has a success at episode 1
    code, out = _gate(capsys, base, runs)
    assert code == 1, out
    assert f"FAIL   {row}  gen-r2r/val_unseen  episode 1: SR 100.0 -> 0.0 (success lost)" in out
    assert "1 episodes regressed (1 successes lost)" in out


def test_a_lost_oracle_success_fails(gated, capsys):
    base, runs = gated
    doctor(runs[0], "3", osr=0.0)
    code, out = _gate(capsys, base, runs)
    assert code == 1 and "episode 3: OSR 100.0 -> 0.0 (oracle success lost)" in out


def test_a_metric_worse_beyond_its_tolerance_fails_within_it_moves(gated, capsys):
    base, runs = gated
    doctor(runs[0], "2", ne=1.0 + 0.4)  # tolerance 0.5 m: listed, passes
    code, out = _gate(capsys, base, runs)
    assert code == 0 and "MOVED  t/default  gen-r2r/val_unseen  episode 2: NE 1.00 -> 1.40 (within tolerance 0.50)" in out
    doctor(runs[0], "2", ne=1.0 + 0.6)
    code, out = _gate(capsys, base, runs)
    assert code == 1 and "FAIL   t/default  gen-r2r/val_unseen  episode 2: NE 1.00 -> 1.60 (+0.60, tolerance 0.50)" in out


def test_the_tolerance_is_the_files(gated, capsys):
    base, runs = gated
    doc = json.loads(base.read_text())
    doc["tolerances"]["spl"] = 0.5
    base.write_text(json.dumps(doc))
    doctor(runs[0], "1", spl=0.4)  # 0.8 -> 0.4: beyond the default 0.05, within the file's 0.5
    code, out = _gate(capsys, base, runs)
    assert code == 0 and "SPL 80.0 -> 40.0 (within tolerance 50.0)" in out


def test_an_improvement_passes_with_the_note(gated, capsys):
    base, runs = gated
    doctor(runs[2], "3", sr=1.0, spl=0.7, ne=2.0)
    code, out = _gate(capsys, base, runs)
    assert code == 0
    assert "BETTER t/local  gen-r2r/val_unseen  episode 3: SR 0.0 -> 100.0; SPL 0.0 -> 70.0; NE 6.00 -> 2.00" in out
    assert out.splitlines()[-1] == ("regression gate: PASS (1 episodes improved: regenerate the baseline with "
                                    "`make baseline` to make them the reference)")


def test_a_gain_does_not_hide_a_loss(gated, capsys):
    base, runs = gated
    doctor(runs[1], "3", sr=1.0, spl=0.8)
    doctor(runs[1], "1", sr=0.0, spl=0.0)  # same SR overall (2 of 3), one success lost
    code, out = _gate(capsys, base, runs)
    assert code == 1 and "episode 1: SR 100.0 -> 0.0 (success lost)" in out and "BETTER t/frontier" in out


def test_a_trigger_metric_that_breaks_fails_per_episode(tmp_path, capsys):
    run = fake_run(tmp_path / "a", [1, 1, 0, 1])
    for eid in "1234":
        doctor(run, eid, perception={"triggers": 3, "correct_triggers": 3, "appearance_events": 3, "triggered_events": 3})
    base = tmp_path / "baseline.json"
    assert main(["regress", "--baseline", str(base), "--update", str(run)]) == 0
    assert next(iter(json.loads(base.read_text())["runs"].values()))["episodes"]["1"]["trigger_recall"] == 1.0
    doctor(run, "4", perception={"triggers": 3, "correct_triggers": 0, "appearance_events": 3, "triggered_events": 0})
    code, out = _gate(capsys, base, [run])
    assert code == 1
    assert "episode 4: trig. P 100.0 -> 0.0 (-100.0, tolerance 25.0); trig. R 100.0 -> 0.0 (-100.0, tolerance 25.0)" in out


def test_gate_fails_when_a_baseline_run_is_not_given(gated, capsys):
    base, runs = gated
    code, out = _gate(capsys, base, runs[:2])
    assert code == 1 and "GONE   t/local" in out and "1 baseline runs not given" in out


def test_a_run_at_another_size_is_never_gated_against_the_default_sizes(gated, capsys):
    """Episode 2 of the large size is another episode than the default size's episode 2."""
    base, runs = gated
    m = runs[2] / "manifest.json"
    doc = json.loads(m.read_text())
    doc["dataset"]["size"] = "large"
    m.write_text(json.dumps(doc))
    code, out = _gate(capsys, base, runs)
    assert code == 1 and "gen-r2r/val_unseen@large: not in the baseline" in out and "GONE   t/local" in out
    doc["dataset"]["size"] = "default"  # the default size, named: the baseline's run
    m.write_text(json.dumps(doc))
    assert _gate(capsys, base, runs)[0] == 0


def test_update_keeps_the_tolerances_of_the_baseline_it_replaces(gated, capsys):
    base, runs = gated
    doc = json.loads(base.read_text())
    doc["tolerances"]["ne"] = 1.25
    base.write_text(json.dumps(doc))
    assert main(["regress", "--baseline", str(base), "--update", *map(str, runs)]) == 0
    assert json.loads(base.read_text())["tolerances"]["ne"] == 1.25


def test_the_makefile_still_regenerates_the_baseline():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "Makefile").read_text()
    recipe = text.split("\nbaseline:", 1)[1].split("\n\n", 1)[0]
    assert "regress --baseline $(BASELINE) --update @reports/out/quick/run_dirs.txt" in recipe
    assert "--episodes $(QUICK_EPISODES)" in recipe and "rm -rf reports/out/quick" in recipe
    gate = text.split("\ngate:", 1)[1].split("\n\n", 1)[0]
    assert "--episodes $(QUICK_EPISODES)" in gate and "regress --baseline $(BASELINE) @reports/out/quick/run_dirs.txt" in gate


def test_the_committed_baseline_is_valid_and_gates_every_table():
    from pathlib import Path

    from evaltool.reports.regress import read_baseline

    root = Path(__file__).resolve().parents[2]
    doc = read_baseline(root / "reports" / "baseline.json")
    from evaltool.ablate.suite import packaged_tables

    assert doc["tables"] == sorted(packaged_tables())
    make_n = int(next(x for x in (root / "Makefile").read_text().splitlines()
                      if x.startswith("QUICK_EPISODES")).split(":=")[1])
    assert {len(e["episodes"]) for e in doc["runs"].values()} == {make_n}


def test_a_ratio_that_becomes_undefined_moves_a_metric_that_vanishes_fails(tmp_path, capsys):
    run = fake_run(tmp_path / "a", [1, 1, 0])
    for eid in "123":
        doctor(run, eid, perception={"triggers": 2, "correct_triggers": 1, "appearance_events": 2, "triggered_events": 1})
    base = tmp_path / "baseline.json"
    assert main(["regress", "--baseline", str(base), "--update", str(run)]) == 0
    doctor(run, "1", perception={"triggers": 0, "correct_triggers": 0, "appearance_events": 2, "triggered_events": 0})  # P undefined, R 0
    doctor(run, "2", perception=None)  # the run no longer records perception at all
    code, out = _gate(capsys, base, [run])
    assert code == 1
    assert ("episode 1: trig. R 50.0 -> 0.0 (-50.0, tolerance 25.0); "
            "trig. P 50.0 -> – (undefined now: its denominator is 0)") in out
    assert "episode 2: trig. P 50.0 -> – (no longer recorded); trig. R 50.0 -> – (no longer recorded)" in out
