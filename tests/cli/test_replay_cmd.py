"""evaltool replay: the table, output folder and every bad input as one line with exit status 2."""

from __future__ import annotations

import json

import pytest

from evaltool.cli.main import main


@pytest.fixture
def strategies(tmp_path):
    from tests.replay_fixtures import write_strategies

    return write_strategies(tmp_path)


def test_replay_command_writes_the_table_and_the_folder(recorded_run, strategies, tmp_path, capsys):
    run, _ = recorded_run
    geo, local = strategies
    out = tmp_path / "rp"
    log = str(run / "episodes" / "1.mcap")
    assert main(["replay", log, "--strategy", str(geo), "--strategy", str(local), "--format", "md", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| geometry |" in text and "| local |" in text and "agree target % (OL)" in text and "*open loop:" in text
    doc = json.loads((out / "replay.json").read_text())
    assert doc["open_loop"] is True and [s["label"] for s in doc["strategies"]] == ["geometry", "local"]
    for s in doc["strategies"]:  # each strategy's own stand-ins end stdout
        listed = text[text.index(f"stand-ins of strategy {s['label']}:"):].splitlines()
        own = listed[1:1 + len(s["stand_ins"])] if s["stand_ins"] else [listed[0]]
        assert own == ([f"  - {x}" for x in s["stand_ins"]] or [f"stand-ins of strategy {s['label']}: none (every component is the real one)"])
    assert len((out / "per_episode.jsonl").read_text().splitlines()) == 2
    assert main(["replay", log, "--strategy", str(geo), "--out", str(out)]) == 2  # no silent overwrite
    assert "already holds a replay" in capsys.readouterr().err
    assert main(["replay", log, "--strategy", str(geo), "--out", str(out), "--overwrite", "--format", "json"]) == 0
    both = capsys.readouterr()
    assert json.loads(both.out)["aggregates"]["geometry"]["frames"] > 0  # stdout stays one JSON document
    assert "stand-ins of strategy geometry:" in both.err


@pytest.mark.parametrize("args, message", [
    (["--agreement-radius", "0"], "agreement_radius"),
    (["--min-pixels", "0"], "min_pixels"),
    (["--preset", "mars"], "mars"),
])
def test_bad_options_are_one_line(recorded_run, strategies, capsys, args, message):
    run, _ = recorded_run
    code = main(["replay", str(run / "episodes" / "1.mcap"), "--strategy", str(strategies[0]), *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_inputs_are_one_line(tmp_path, strategies, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("policy_config: {decision_maker: nobody}\n")
    assert main(["replay", str(tmp_path), "--strategy", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "nobody" in err and len(err.strip().splitlines()) == 1
    assert main(["replay", str(tmp_path / "none"), "--strategy", str(strategies[0])]) == 2
    assert "no such episode log or run folder" in capsys.readouterr().err
