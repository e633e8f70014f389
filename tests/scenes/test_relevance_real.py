"""Trigger relevance on a real-format scan: an R2R-CE episode closed-loop with grounding on an MP3D-format
scan the test writes; a relevant object is any visible object of a category the instruction manager
extracted (R2R-CE has no landmark ids), matched through the category names ("sofa" -> couch)."""

from __future__ import annotations

import json

import pytest

from evaltool.cli.main import main
from evaltool.runs.config import RecordConfig, RunConfig
from evaltool.runs.runner import run_benchmark
from evaltool.scenes.lookup import RELEVANCE_CAVEAT, category_object_ids, scene_category
from evaltool.scenes.resolve import open_scene
from tests.scenes.scans import r2r_ce_episode, write_mp3d_scan, write_r2r_ce_split

SCAN = "synthScan01"
TEXT = "Walk past the sofa and stop at the kitchen counter."
COUCH, COUNTER = 2, 4  # the scan's object ids (tests/scenes/scans.py)


@pytest.fixture(scope="module")
def scan_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("relevance")
    scenes = tmp / "scene_datasets"
    write_mp3d_scan(scenes / "mp3d", SCAN)
    write_r2r_ce_split(tmp / "r2r_ce", [r2r_ce_episode(1, SCAN, text=TEXT)])
    cfg = RunConfig(benchmark="r2r-ce", split="val_unseen", policy="sparsenav-oracle", scenes_dir=str(scenes),
                    episodes_dir=str(tmp / "r2r_ce"), out=str(tmp / "run"), bootstrap=0,
                    policy_config={"semantic_scope": "instruction", "schedule": "continuous"},
                    record=RecordConfig(enabled=True, observation_every=0))
    result = run_benchmark(cfg)
    assert (result.completed, result.failed) == (1, 0)
    row = json.loads((result.out_dir / "per_episode.jsonl").read_text().splitlines()[0])
    return result.out_dir, scenes, row


def test_lookup_names_the_scans_categories(scan_run):
    _, scenes, _ = scan_run
    scene = open_scene(f"mp3d/{SCAN}/{SCAN}.glb", scenes)
    assert category_object_ids(scene, ["sofa", "kitchen counters", "lamp"]) == {
        "sofa": (COUCH,), "kitchen counters": (COUNTER,), "lamp": ()}
    assert scene_category({"couch"}, "sofa") == "couch" and scene_category({"couch"}, "lamp") is None


def test_relevant_objects_localization_and_recall_on_a_real_format_scan(scan_run):
    _, _, row = scan_run
    block = row["stats"]["perception"]
    assert block["relevance"] == "category"
    decisions = block["decisions"]
    assert {lab for d in decisions for lab in d["active"]} == {"sofa", "kitchen counter"}
    relevant = {o for d in decisions for o in d["relevant"]}
    assert relevant <= {COUCH, COUNTER} and COUNTER in relevant  # seen while its sub-goal was active
    # continuous: every decision fires; a decision with a relevant object in view is a correct trigger
    assert all(d["fired"] for d in decisions if d["active"])
    p = row["perception"]
    assert p["appearance_events"] >= 1 and p["triggered_events"] == p["appearance_events"] and p["trigger_recall"] == 1.0
    assert p["correct_triggers"] == sum(1 for d in decisions if d["fired"] and d["relevant"])
    # the gold landmarks are the objects seen while relevant; M_S's entries match them by category
    assert {g["id"] for g in block["gold_landmarks"]} == {str(o) for o in relevant}
    labels = {e["label"] for e in block["landmarks"]}
    assert "kitchen counter" in labels and labels <= {"sofa", "kitchen counter"}
    assert p["matched_entries"] >= 1 and p["localization_error_mean"] is not None and p["localization_error_mean"] < 1.0
    assert p["unmatched_entries"] == 0 and p["never_localized_share"] is not None


def test_score_from_the_logs_agrees_and_repeats_the_caveat(scan_run, capsys):
    out, _, row = scan_run
    capsys.readouterr()
    assert main(["score", str(out), "--format", "json", "--bootstrap", "0"]) == 0
    s = json.loads(capsys.readouterr().out)["perception"]
    p = row["perception"]
    for k in ("triggers", "correct_triggers", "appearance_events", "triggered_events", "matched_entries"):
        assert s[k] == p[k], k
    assert s["relevance"] == ["category"]
    assert main(["score", str(out), "--bootstrap", "0"]) == 0
    assert RELEVANCE_CAVEAT in capsys.readouterr().out
