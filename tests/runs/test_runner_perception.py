"""A run with semantic scope: perception in rows, summary and manifest; recomputed from the logs alone."""

from __future__ import annotations

import json

import pytest

from evaltool.runs.config import RecordConfig
from evaltool.runs.runner import run_benchmark
from tests.runs.test_runner import _config, _score_json

pytestmark = pytest.mark.slow  # two simulated episodes

KEYS = ("triggers", "correct_triggers", "appearance_events", "triggered_events", "trigger_precision", "trigger_recall",
        "correct_triggers_per_decision", "possible_triggers_per_decision", "trigger_recall_per_decision",
        "encoder_passes_per_episode", "decoder_passes_per_episode", "labels_prompted_per_episode",
        "matched_entries", "queried_landmarks", "never_localized_share", "segmentation_calls_per_episode")


def test_perception_metrics_reach_rows_summary_and_score_from_logs(tiny_bench, tmp_path, capsys):
    out = tmp_path / "sem"
    cfg = _config(tiny_bench, out, policy="sparsenav", limit=2, record=RecordConfig(enabled=True, observation_every=0),
                  policy_config={"semantic_scope": "instruction"})
    run_benchmark(cfg)
    rows = [json.loads(x) for x in (out / "per_episode.jsonl").read_text().splitlines()]
    assert all(r["status"] == "ok" and r["perception"]["segmentation_calls"] >= 1 for r in rows)
    summary = json.loads((out / "summary.json").read_text())["perception"]
    assert summary["episodes"] == 2 and summary["triggers"] == sum(r["perception"]["triggers"] for r in rows)
    assert summary["trigger_precision"] is not None and 0 < summary["trigger_precision"] <= 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert any(s.startswith("segmenter: oracle") for s in manifest["stand_ins"])
    assert any(s.startswith("visibility:") for s in manifest["stand_ins"])
    from_logs = _score_json(capsys, [str(out)])["perception"]
    for k in KEYS:
        assert from_logs[k] == pytest.approx(summary[k]), k
    assert from_logs["localization_error_mean"] == pytest.approx(summary["localization_error_mean"], abs=1e-3)


def test_score_table_lists_perception_and_an_old_trigger_record_is_one_clear_error(tiny_bench, tmp_path, capsys):
    from evaltool.cli.main import main
    from evaltool.errors import LogError
    from evaltool.logs import schemas as S
    from evaltool.logs.scoring import load_perception
    from evaltool.logs.writer import EpisodeLogWriter
    from tests.runs.bench import load_tiny

    ep = load_tiny(tiny_bench[2])[0]
    d = tmp_path / "old"
    d.mkdir()
    with EpisodeLogWriter(d / "1.mcap") as w:
        w.write_episode(ep, 0)
        w.write_step(0, 0, ep.start_position, 0.0, None, stop=False, distance_to_goal=1.0)
        w.write_trigger(0, 0, "subinstruction", True, ["couch"], "seen", decision=0, active=["couch"], visible=[1],
                        relevant=[1])
    assert load_perception(d)[0].relevant == (frozenset({"1"}),)  # a log without the per-decision variant's set
    capsys.readouterr()
    assert main(["score", str(d), "--bootstrap", "20"]) == 0
    assert "trigger precision 1.000" in capsys.readouterr().out
    with EpisodeLogWriter(d / "1.mcap") as w:
        w.write_episode(ep, 0)
        w._write_small(S.TRIGGER, 0, {"timestamp": S.foxglove_time(0), "step_index": 0, "fired": True})
    with pytest.raises(LogError, match="1.mcap: /perception/trigger message 0 lacks 'fired' or 'relevant'"):
        load_perception(d)
