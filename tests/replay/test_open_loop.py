"""Open-loop replay of recorded runs and imported robot logs: reproduction, divergence, truth, truncation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evaltool.errors import LogError
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.writer import EpisodeLogWriter, LogConfig
from evaltool.replay import ReplayOptions, replay_logs, strategy_from_mapping
from evaltool.replay.sources import find_sources
from tests.replay_fixtures import RECORDED

ORACLE_FF = {"policy_config": {"decision_maker": "oracle", "candidate_set": "frontier+front"}}


def _strategy(doc, label):
    return strategy_from_mapping(doc, label=label)


@pytest.mark.slow
def test_replay_with_the_recorded_strategy_reproduces_triggers_segmentation_and_decisions(recorded_run):
    run, _ = recorded_run
    result = replay_logs([run], [_strategy({"policy_config": RECORDED}, "as-recorded")])
    assert not result.failed and len(result.rows) == 4  # every episode of the run
    for r in result.rows:
        with EpisodeLogReader(r["log"]) as log:
            n_logged = len(log.decisions())
            n_frames = sum(1 for _ in log.observations(decode_rgb=False))
            fired = [m for _, m in log.messages(S.TRIGGER.topic) if m["fired"]]
        a = r["agreement"]
        assert r["decisions_replayed"] == n_logged == a["decisions"] and r["frames"] == n_frames
        assert a["by_candidate"] == a["by_target"] == n_logged and a["first_divergence"] is None
        # the rebuilt M_G offers exactly the logged candidate sets (ids and positions) at every decision
        cs = r["candidate_sets"]
        assert cs["compared"] >= n_logged - 1 and cs["same"] == cs["compared"]
        # every logged trigger evaluation (fired, query, relevant objects) and segmentation call again
        lg = r["logged"]
        assert lg["triggers_compared"] >= n_logged - 1 and lg["triggers_same"] == lg["triggers_compared"]
        assert r["segmentation"]["calls"] == lg["segmentation_calls"] == len(fired) >= 1
        assert [d["decision"] for d in r["perception"] if d["fired"]] == [m["decision"] for m in fired]
        assert r["truth"] == "log" and r["memory"]["entries"] >= 1 and r["memory"]["localization_error_median"] < 1.0
    agg = result.aggregates["as-recorded"]
    assert agg["agree_by_candidate"] == agg["agree_by_target"] == 1.0
    # measured: 4 of 7 triggers saw an object of the active sub-instruction (the rules manager's look-ahead
    # query also fires on the next sub-goal's labels, which the paper's definition does not count), 5 of 6
    # appearance events triggered; the per-decision variant (look-ahead counted) gives 6 / 7 and 6 / 8
    assert agg["trigger_precision"] == pytest.approx(4 / 7) and agg["trigger_recall"] == pytest.approx(5 / 6)
    assert agg["trigger_precision_per_decision"] == pytest.approx(6 / 7)
    assert agg["trigger_recall_per_decision"] == pytest.approx(6 / 8)
    assert any("privileged ground truth" in n for n in result.notes) and any(n.startswith("open loop") for n in result.notes)


def test_dense_on_demand_fires_for_the_instruction_query_on_a_hand_checked_episode(recorded_run):
    """Episode 1 ("... approach the cabinet ..."): with the instruction scope the query is the active
    cabinet and, looked ahead (the rules manager), the next sub-goal's rug; the trigger fires once, at
    decision 2, when rug 0 enters view, and its cooldown covers decision 4, where cabinet 7 appears.
    The paper's definition: the rug is the look-ahead sub-goal's, not relevant to the active one, so the
    trigger at 2 is wrong (P = 0/1) and the one appearance event (cabinet 7 at 4) gets no call (R = 0/1).
    The per-decision variant counts the rug and every decision with an unlocalized landmark in view
    (2, 3, 4): P = 1/1, R = 1/3. With the dense scope the on-demand trigger watches the same instruction
    query, so it fires where the instruction scope does (decision 2, for the rug; the shoe rack judged
    visible at decision 0 is no label of the instruction and fires nothing) and its cooldown covers
    decision 4 alike: one call, prompting all 35 categories, P = 0/1, R = 0/1 (per decision: 1/1, 1/3)."""
    run, _ = recorded_run
    inst = _strategy({"policy_config": RECORDED}, "instruction")
    dense = _strategy({"policy_config": {**RECORDED, "semantic_scope": "dense"}}, "dense")
    res = replay_logs([run / "episodes" / "1.mcap"], [inst, dense])
    i, d = (next(r for r in res.rows if r["strategy"] == k) for k in ("instruction", "dense"))
    assert [p["decision"] for p in i["perception"] if p["fired"]] == [2] and i["perception"][2]["visible"] == [0]
    assert i["perception"][2]["query"] == ["cabinet", "rug"] and i["perception"][2]["active"] == ["cabinet"]
    assert [p["relevant"] for p in i["perception"]] == [[], [], [], [], [7], []]
    assert [p["decision"] for p in d["perception"] if p["fired"]] == [2]
    assert d["perception"][0]["reason"] == "active landmark not judged visible"
    assert d["segmentation"]["calls"] == i["segmentation"]["calls"] == 1
    assert len(d["perception"][2]["query"]) == 35 and i["perception"][2]["query"] == ["cabinet", "rug"]
    ti, td = i["triggers"], d["triggers"]
    assert (ti["triggers"], ti["correct_triggers"], ti["appearance_events"], ti["triggered_events"]) == (1, 0, 1, 0)
    assert (ti["precision"], ti["recall"]) == (0.0, 0.0)
    assert (ti["precision_per_decision"], ti["recall_per_decision"]) == (1.0, pytest.approx(1 / 3))
    assert (td["triggers"], td["correct_triggers"], td["appearance_events"], td["triggered_events"]) == (1, 0, 1, 0)
    assert (td["precision_per_decision"], td["recall_per_decision"]) == (1.0, pytest.approx(1 / 3))
    assert d["agreement"]["share_by_target"] == 1.0  # the oracle's choices do not depend on the memory


def test_another_candidate_set_diverges_and_says_where(recorded_run):
    run, _ = recorded_run
    local = _strategy({"policy_config": {"decision_maker": "oracle", "candidate_set": "local"}}, "local")
    result = replay_logs([run / "episodes" / "1.mcap", run / "episodes" / "2.mcap"], [local])
    agg = result.aggregates["local"]
    assert agg["agree_by_target"] < 0.6 and agg["diverged_episodes"] >= 1
    div = [r["agreement"]["first_divergence"] for r in result.rows if r["agreement"]["first_divergence"]]
    assert div and all({"index", "step", "logged", "replayed"} <= set(d) and d["index"] >= 0 for d in div)


def test_geometry_only_replay_needs_no_scene_and_a_privileged_maker_does(recorded_run, tmp_path):
    run, _ = recorded_run
    geo = _strategy({"decisions": False, "policy_config": {"candidate_set": "frontier+front", "semantic_scope": "none"}}, "geo")
    res = replay_logs([run / "episodes" / "1.mcap"], [geo], ReplayOptions(scenes_root=str(tmp_path / "nowhere")))
    row = res.rows[0]
    assert not res.failed and row["agreement"] is None and row["frames"] > 0
    # the geometry alone reproduces the logged candidate sets too (the logged choices are marked visited)
    assert row["candidate_sets"]["compared"] > 0 and row["candidate_sets"]["same"] == row["candidate_sets"]["compared"]
    # a non-privileged maker needs no scene either: the log-replay maker re-issues every logged decision
    lr = _strategy({"policy_config": {**RECORDED, "decision_maker": "log-replay",
                                      "decision_maker_config": {"log_dir": str(run / "episodes")}}}, "log-replay")
    res = replay_logs([run / "episodes" / "1.mcap"], [lr], ReplayOptions(scenes_root=str(tmp_path / "nowhere")))
    assert not res.failed and res.rows[0]["agreement"]["share_by_candidate"] == 1.0
    assert not any("privileged ground truth" in n for n in res.notes)
    # a lone log outside its run folder: the oracle has no scene for its goal distance
    lone = tmp_path / "lone.mcap"
    lone.write_bytes((run / "episodes" / "1.mcap").read_bytes())
    res = replay_logs([lone], [_strategy(ORACLE_FF, "oracle")])
    assert len(res.failed) == 1 and "need the episode's ground truth" in res.failed[0]["error"]


def _rewrite(src, dst, small_batch_bytes: int) -> None:
    """Copy a log message by message with small chunks flushed every ``small_batch_bytes`` (a long
    recording's layout), so a cut part-way keeps the poses and decisions written before it."""
    with EpisodeLogReader(src) as r, EpisodeLogWriter(dst, LogConfig(small_batch_bytes=small_batch_bytes)) as w:
        for topic, t, data in r.iter_raw(list(r.topics())):
            ch = S.BY_TOPIC[topic]
            if ch.small:
                w._write_small(ch, t, json.loads(data))
            else:
                w._write_image(ch, t, data)


def test_truncated_log_replays_what_it_holds_and_says_where_it_ends(recorded_run, tmp_path):
    run, _ = recorded_run
    full = tmp_path / "full.mcap"
    _rewrite(run / "episodes" / "3.mcap", full, 2048)
    cut = tmp_path / "cut" / "3.mcap"
    cut.parent.mkdir()
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.55)])
    strat = _strategy({"decisions": False, "policy_config": {"candidate_set": "frontier+front"}}, "geo")
    res = replay_logs([cut], [strat])
    assert len(res.failed) == 1 and "--recover" in res.failed[0]["error"]
    whole = replay_logs([full], [strat]).rows[0]
    row = replay_logs([cut], [strat], ReplayOptions(recover=True)).rows[0]
    t = row["truncated"]
    assert row["status"] == "ok" and "damaged after" in t["damage"]
    assert 0 < t["last_step"] < whole["steps"] - 1 and 0 < row["frames"] < whole["frames"]
    # every frame up to the last surviving pose (a step may outlive its camera pose), none past it
    assert t["last_step"] <= row["frames"] <= t["last_step"] + 1
    assert row["frames"] + t["frames_without_pose"] <= whole["frames"]
    assert any("truncated log" in n and f"step {t['last_step']}" in n for n in row["notes"])


@pytest.fixture(scope="module")
def realsense_log(shared_data, tmp_path_factory):
    from evaltool.logs.importer import import_log

    out = tmp_path_factory.mktemp("rs") / "rs.mcap"
    import_log(shared_data / "logs" / "realsense_d435_single_depth_color_640x480.bag", "realsense", "walk to the desk", out)
    return out


def test_imported_robot_log_without_truth_gives_counts_and_a_no_truth_note(realsense_log):
    inst = _strategy({"decisions": False, "policy_config": {**RECORDED, "decision_maker": "log-replay",
                                                            "decision_maker_config": {"log_dir": "."}}}, "oracle-seg")
    res = replay_logs([realsense_log], [inst])  # the oracle segmenter needs the log's truth
    assert len(res.failed) == 1 and "need the log's ground truth" in res.failed[0]["error"]
    geo = _strategy({"decisions": False, "policy_config": {"candidate_set": "frontier+front", "semantic_scope": "none"}}, "geo")
    res = replay_logs([realsense_log], [geo])
    row = res.rows[0]
    assert row["status"] == "ok" and row["frames"] == 2 and row["truth"] is None
    assert row["triggers"]["precision"] is None and row["triggers"]["recall"] is None
    assert row["cost"]["geometry.map_update"]["calls"] == 2
    assert row["cost"]["geometry.map_update"]["pixels"] == 2 * 640 * 480
    assert res.aggregates["geo"]["trigger_recall"] is None
    assert any(n.startswith("no truth for 1 episode") for n in res.notes)
    assert any("no decisions" in n for n in row["notes"])


def test_a_label_sidecar_supplies_truth_for_a_robot_log(realsense_log, tmp_path):
    log = tmp_path / "rs.mcap"
    log.write_bytes(realsense_log.read_bytes())
    (tmp_path / "rs.truth.json").write_text(json.dumps({"version": 1, "frames": [
        {"step_index": 0, "visible": ["desk", "chair"], "relevant": ["desk"]},
        {"step_index": 1, "visible": ["chair"], "relevant": ["desk"]}]}))
    assert find_sources([log])[0].sidecar == tmp_path / "rs.truth.json"
    geo = _strategy({"decisions": False, "policy_config": {"candidate_set": "frontier+front", "semantic_scope": "none"}}, "geo")
    row = replay_logs([log], [geo]).rows[0]
    assert row["truth"] == "sidecar:rs.truth.json"
    # the desk is in view at step 0 only (one appearance event); scope none fires nothing: recall 0 of 1,
    # precision undefined; the sidecar gives no per-decision variant
    t = row["triggers"]
    assert (t["appearance_events"], t["triggered_events"], t["recall"], t["precision"]) == (1, 0, 0.0, None)
    assert t["recall_per_decision"] is None


def test_missing_inputs_are_one_clear_error(tmp_path):
    with pytest.raises(LogError, match="no such episode log or run folder"):
        find_sources([tmp_path / "nope"])
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(LogError, match="not an episode log"):
        find_sources([tmp_path / "x.txt"])
    with pytest.raises(LogError, match="no \\*.mcap episode logs"):
        find_sources([tmp_path])


def test_agreement_rules():
    from types import SimpleNamespace

    from evaltool.replay.open_loop import _agrees

    cand = SimpleNamespace(id=3, position=np.array([1.0, 0.0, -2.0]))
    near = {"candidate_id": 3, "target": [1.3, 0.0, -2.0], "stop": False}
    assert _agrees(near, cand, False, 0.5) == (True, True)
    assert _agrees({**near, "candidate_id": 4}, cand, False, 0.5) == (False, True)  # another id, same place
    assert _agrees({**near, "target": [2.0, 0.0, -2.0]}, cand, False, 0.5) == (False, False)  # 1 m away
    assert _agrees({"candidate_id": 3, "target": None, "stop": False}, cand, False, 0.5) == (True, True)  # id only
    assert _agrees({"candidate_id": None, "target": None, "stop": True}, None, True, 0.5) == (True, True)
    assert _agrees(near, None, True, 0.5) == (False, False)  # replayed stop where the log went on
    assert _agrees({"candidate_id": None, "target": None, "stop": False}, None, False, 0.5) == (True, True)
