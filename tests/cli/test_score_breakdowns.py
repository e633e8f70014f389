"""`evaltool score` breakdowns: per-episode files in the format their name says, tables per scene /
split / language, one episode log scored alone, and what a requested metric or an imported log needs."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from evaltool.errors import ConfigError
from evaltool.io.vlnce import read_episodes
from tests.adversarial.conftest import Unchanged, assert_error, run_cli, write_files


def _rows(capsys, files, tmp_path, name="rows.jsonl", *extra):
    out = tmp_path / name
    code, text, err = run_cli(capsys, *files.score_args("--per-episode", str(out), *extra))
    assert code == 0, err
    return out, text


def test_per_episode_csv_holds_the_jsonl_values_and_the_scene(files, tmp_path, capsys):
    jsonl, _ = _rows(capsys, files, tmp_path)
    table, _ = _rows(capsys, files, tmp_path, "rows.csv")
    as_json = [json.loads(line) for line in jsonl.read_text().splitlines()]
    as_csv = list(csv.DictReader(io.StringIO(table.read_text())))
    assert len(as_csv) == len(as_json) == 6
    head = table.read_text().splitlines()[0].split(",")
    assert head[:3] == ["episode_id", "scene_id", "split"] and head[-4:] == ["distance", "d0_source", "dtw", "note"]
    scenes = {e.episode_id: e.scene_id for e in read_episodes(files.episodes)}
    for j, c in zip(as_json, as_csv, strict=True):
        assert c["episode_id"] == j["episode_id"] and c["scene_id"] == j["scene_id"] == scenes[j["episode_id"]]
        for metric in ("sr", "spl", "ne", "ndtw"):
            assert float(c[metric]) == pytest.approx(j[metric], abs=0)
    # its own csv is replaced without --overwrite
    _rows(capsys, files, tmp_path, "rows.csv")


@pytest.mark.bad_input("outputs", "score")
@pytest.mark.parametrize("name, says", [
    ("rows.txt", "'rows.txt' names no format: end it in .jsonl"),
    ("rows.json", "'rows.json' names no format"),
    ("rows", "'rows' names no format"),
])
def test_a_per_episode_name_without_a_format_is_refused(files, tmp_path, capsys, name, says):
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *files.score_args("--per-episode", str(tmp_path / name)))
    assert_error(code, err, says)
    assert out == ""
    guard.check()


@pytest.mark.bad_input("outputs", "score")
def test_a_csv_of_yours_is_kept(files, tmp_path, capsys):
    mine = tmp_path / "mine.csv"
    mine.write_text("name,value\nx,1\n")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", str(mine)))
    assert_error(code, err, "--overwrite")
    guard.check()


def test_by_scene_is_the_table_per_scene(files, tmp_path, capsys):
    jsonl, _ = _rows(capsys, files, tmp_path)
    per = [json.loads(line) for line in jsonl.read_text().splitlines()]
    code, out, err = run_cli(capsys, *files.score_args("--by", "scene", "--format", "json"))
    assert code == 0, err
    doc = json.loads(out)
    assert doc["by"] == "scene" and doc["all"]["episodes"] == 6
    scenes = sorted({r["scene_id"] for r in per})
    assert sorted(doc["groups"]) == scenes and sum(g["episodes"] for g in doc["groups"].values()) == 6
    for scene, group in doc["groups"].items():
        mine = [r for r in per if r["scene_id"] == scene]
        assert group["episodes"] == len(mine)
        for metric in ("sr", "spl", "ne"):
            assert group["metrics"][metric] == pytest.approx(np.mean([r[metric] for r in mine]), abs=1e-12)
        lo, hi = group["ci95"]["ne"]
        assert lo <= group["metrics"]["ne"] <= hi
    code, table, _ = run_cli(capsys, *files.score_args("--by", "scene"))
    assert code == 0 and all(f"== scene {s} (" in table for s in scenes)
    code, text, _ = run_cli(capsys, *files.score_args("--by", "split", "--format", "csv"))
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0][:2] == ["split", "metric"] and {r[0] for r in rows[1:]} == {"all", "val_unseen"}


def test_by_language_on_rxr_style_episodes(real, tmp_path, capsys):
    episodes, gt, preds = real.copy()
    for i, ep in enumerate(episodes["episodes"]):
        ep["instruction"]["language"] = ("en-US", "hi-IN", "te-IN")[i % 3]
    f = write_files(tmp_path / "in", episodes, gt, preds)
    code, out, err = run_cli(capsys, *f.score_args("--by", "language", "--format", "json"))
    assert code == 0, err
    groups = json.loads(out)["groups"]
    assert sorted(groups) == ["en-US", "hi-IN", "te-IN"] and [g["episodes"] for g in groups.values()] == [2, 2, 2]


@pytest.mark.bad_input("inputs", "score")
def test_by_language_without_languages_says_why(files, capsys):
    code, out, err = run_cli(capsys, *files.score_args("--by", "language"))
    assert_error(code, err, "--by language: 6 of 6 episodes have no language", "RxR-CE episodes carry instruction.language")
    assert out == ""


@pytest.mark.bad_input("inputs", "library")
def test_a_requested_metric_that_needs_gt_is_an_error(files):
    import evaltool
    from evaltool.io.predictions import read_predictions

    episodes = read_episodes(files.episodes)  # no gt attached
    preds = read_predictions([files.predictions]).trajectories
    with pytest.raises(ConfigError, match="metrics ndtw, cls need the gt locations and no episode has them"):
        evaltool.score(episodes, preds, evaltool.ScoreOptions(metrics=("sr", "ndtw", "cls")))
    result = evaltool.score(episodes, preds)  # the default set: left out, with a note
    assert "ndtw" not in result.metrics and any("ndtw" in n for n in result.notes)


def test_one_episode_log_scores_alone(recorded_run, capsys):
    run, _ = recorded_run
    logs = sorted((run / "episodes").glob("*.mcap"))
    code, out, err = run_cli(capsys, "score", str(run), "--format", "json", "--bootstrap", "0")
    assert code == 0, err
    code, one, err = run_cli(capsys, "score", str(logs[0]), "--format", "json", "--bootstrap", "0",
                             "--per-episode", str(run.parent / "one.jsonl"))
    assert code == 0, err
    assert json.loads(one)["episodes"] == 1
    row = json.loads((run.parent / "one.jsonl").read_text())
    whole = [json.loads(line) for line in (run / "per_episode.jsonl").read_text().splitlines()]
    mine = next(r for r in whole if str(r["episode_id"]) == row["episode_id"])
    assert row["sr"] == mine["sr"]


def test_an_imported_robot_log_says_why_sr_is_0_and_counts_no_steps(shared_data, tmp_path, capsys):
    from evaltool.logs.importer import import_log

    log = tmp_path / "nav2.mcap"
    import_log(shared_data / "logs" / "nav2_turtlebot.mcap", "nav2", "go to the kitchen", log, goal=(1.0, 0.0, 2.0))
    code, out, err = run_cli(capsys, "score", str(log), "--format", "json", "--bootstrap", "0")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["metrics"]["sr"] == 0.0
    assert any("1 of 1 episodes ended without STOP" in n for n in doc["notes"])
    assert doc["metrics"]["steps"] is None and doc["excluded"]["steps"] == 1
    assert any("steps: 1 episodes log poses without actions" in n for n in doc["notes"])
