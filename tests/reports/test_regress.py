"""The regression gate: passes on its own baseline, fails on a doctored SR, explicit --update."""

from __future__ import annotations

import json

from evaltool.cli.main import main
from tests.reports.fake_runs import fake_run


def _runs(tmp_path):
    return [fake_run(tmp_path / "a", [1, 1, 0, 1, 1, 1, 0, 1], rows_label="t/a"),
            fake_run(tmp_path / "b", [1, 0, 0, 1, 1, 0, 1, 1], rows_label="t/b", policy_config={"candidate_set": "local"})]


def test_gate_passes_on_its_baseline_and_fails_on_a_doctored_sr(tmp_path, capsys):
    runs = _runs(tmp_path)
    base = tmp_path / "baseline.json"
    assert main(["regress", "--baseline", str(base), "--update", *map(str, runs)]) == 0
    doc = json.loads(base.read_text())
    assert len(doc["runs"]) == 2
    sr = next(iter(doc["runs"].values()))["metrics"]["sr"]
    assert sr["tolerance"] == (sr["ci95"][1] - sr["ci95"][0]) / 2 > 0
    capsys.readouterr()
    assert main(["regress", "--baseline", str(base), *map(str, runs)]) == 0
    assert "regression gate: PASS" in capsys.readouterr().out
    # doctor run a: every success becomes a failure (SR 75% -> 0%, beyond the 8-episode CI half-width)
    rows_file = runs[0] / "per_episode.jsonl"
    rows = [json.loads(x) for x in rows_file.read_text().splitlines()]
    for r in rows:
        r["sr"] = 0.0
    rows_file.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["regress", "--baseline", str(base), *map(str, runs)]) == 1
    out = capsys.readouterr().out
    assert "FAIL SR" in out and "regression gate: FAIL: 1 metric regressions" in out
    assert "6 episodes went from success to failure" in out


def test_gate_fails_when_a_baseline_run_is_not_given(tmp_path, capsys):
    runs = _runs(tmp_path)
    base = tmp_path / "baseline.json"
    main(["regress", "--baseline", str(base), "--update", *map(str, runs)])
    capsys.readouterr()
    assert main(["regress", "--baseline", str(base), str(runs[0])]) == 1
    assert "GONE" in capsys.readouterr().out


def test_gate_bad_input_is_one_line(tmp_path, capsys):
    runs = _runs(tmp_path)
    assert main(["regress", "--baseline", str(tmp_path / "none.json"), str(runs[0])]) == 2
    err = capsys.readouterr().err
    assert "no baseline file" in err and "--update" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "bad.json").write_text("{")
    assert main(["regress", "--baseline", str(tmp_path / "bad.json"), str(runs[0])]) == 2
    assert "invalid JSON" in capsys.readouterr().err
    assert main(["regress", "--baseline", str(tmp_path / "x.json"), "--update", str(tmp_path / "nope")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_gate_fails_when_trigger_recall_breaks(tmp_path, capsys):
    run = fake_run(tmp_path / "a", [1, 1, 0, 1])
    rows_file = run / "per_episode.jsonl"

    def set_possible(correct: int) -> None:
        rows = [json.loads(x) for x in rows_file.read_text().splitlines()]
        for r in rows:
            r["perception"] = {"triggers": 3, "correct_triggers": correct, "appearance_events": 3,
                               "triggered_events": correct}
        rows_file.write_text("".join(json.dumps(r) + "\n" for r in rows))

    set_possible(3)
    base = tmp_path / "baseline.json"
    assert main(["regress", "--baseline", str(base), "--update", str(run)]) == 0
    set_possible(0)  # the trigger never fires correctly any more
    capsys.readouterr()
    assert main(["regress", "--baseline", str(base), str(run)]) == 1
    out = capsys.readouterr().out
    assert "FAIL trig. R" in out and "FAIL trig. P" in out


def test_baseline_path_that_is_a_folder(tmp_path, capsys):
    runs = _runs(tmp_path)
    (tmp_path / "dir").mkdir()
    assert main(["regress", "--baseline", str(tmp_path / "dir"), "--update", str(runs[0])]) == 2
    assert "is a folder" in capsys.readouterr().err
