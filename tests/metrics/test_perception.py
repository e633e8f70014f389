"""Perception metrics: the paper's trigger precision / recall (per appearance event), the per-decision
variant, pooling and its bootstrap, localization matching, cost."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.metrics.perception import (
    GoldLandmark,
    PerceptionEpisode,
    appearance_events,
    call_passes,
    from_block,
    match_entries,
    summarize,
    trigger_counts,
)


def _sets(*xs):
    return tuple(frozenset(x) for x in xs)


def _ep(fired, relevant, unlocalized=None, prompted=None, **kw):
    return PerceptionEpisode("e", np.array(fired, bool), None if relevant is None else _sets(*relevant),
                             None if prompted is None else _sets(*prompted),
                             None if unlocalized is None else _sets(*unlocalized), **kw)


#          decision:  0     1      2      3     4           5      6           7      8     9
FIRED = [0, 0, 1, 1, 0, 0, 1, 0, 0, 1]
RELEVANT = [(), ("a",), ("a",), (), ("a", "b"), ("b",), ("b", "c"), ("c",), (), ("c",)]
# the per-decision variant's set: a is reliably localized after the call at 2, b and c after the one at 6
UNLOCALIZED = [(), ("a",), ("a",), (), ("b",), ("b",), ("b", "c"), (), (), ()]


def test_appearance_events_of_a_hand_made_sequence():
    # a appears at 1 (triggered at 2), leaves at 3, re-appears at 4 and leaves at 5 untriggered; b appears
    # at 4 and is triggered at 6; c appears at 6 (triggered at once), leaves at 8, re-appears at 9 (triggered)
    ev = appearance_events(np.array(FIRED, bool), _sets(*RELEVANT))
    assert [(e.key, e.start, e.end, e.triggered_at) for e in ev] == [
        ("a", 1, 2, 2), ("a", 4, 4, None), ("b", 4, 6, 6), ("c", 6, 7, 6), ("c", 9, 9, 9)]


def test_paper_and_per_decision_numbers_of_a_hand_made_sequence():
    s = summarize([_ep(FIRED, RELEVANT, UNLOCALIZED)], n_boot=0)
    # paper: 4 triggers (2, 3, 6, 9), correct where something relevant was in view: 2, 6, 9
    assert (s["triggers"], s["correct_triggers"]) == (4, 3) and s["trigger_precision"] == pytest.approx(3 / 4)
    # 5 appearance events, 4 followed by a call while still in view
    assert (s["appearance_events"], s["triggered_events"]) == (5, 4) and s["trigger_recall"] == pytest.approx(4 / 5)
    # per decision: possible at 1, 2, 4, 5, 6; correct (fired there) at 2 and 6
    assert (s["possible_triggers_per_decision"], s["correct_triggers_per_decision"]) == (5, 2)
    assert s["trigger_precision_per_decision"] == pytest.approx(2 / 4)
    assert s["trigger_recall_per_decision"] == pytest.approx(2 / 5)


def test_a_call_counts_for_an_event_only_when_its_query_names_the_object():
    # truth-track replays: a fired call whose query does not name the visible relevant object serves nothing
    c = trigger_counts([1, 1], _sets(("a",), ("a",)), prompted=_sets((), ("a",)))
    assert (c["correct_triggers"], c["appearance_events"], c["triggered_events"]) == (1, 1, 1)
    c = trigger_counts([1, 0], _sets(("a",), ("a",)), prompted=_sets((), ()))
    assert (c["correct_triggers"], c["triggered_events"]) == (0, 0)
    # a call before the object enters view does not count for it
    c = trigger_counts([1, 0, 0], _sets((), ("a",), ("a",)))
    assert (c["appearance_events"], c["triggered_events"], c["correct_triggers"]) == (1, 0, 0)


def test_pooling_is_a_ratio_of_sums_with_an_episode_bootstrap():
    a = _ep([1, 1, 1, 1], [("x",), ("x",), ("x",), ("x",)])  # 4 correct of 4, 1 event triggered
    b = _ep([1, 0, 0], [(), ("y",), ()])  # 0 correct of 1, 1 event missed
    s = summarize([a, b], n_boot=500, seed=3)
    assert s["trigger_precision"] == pytest.approx(4 / 5)  # not the mean of 1.0 and 0.0
    assert s["trigger_recall"] == pytest.approx(1 / 2)
    lo, hi = s["ci95"]["trigger_precision"]
    assert 0.0 <= lo < 0.8 < hi <= 1.0
    assert summarize([a, b], n_boot=500, seed=3)["ci95"] == s["ci95"]  # seeded
    assert s["trigger_recall_per_decision"] is None and s["possible_triggers_per_decision"] is None  # not recorded
    none = summarize([_ep([0, 0], [(), ()])], n_boot=100)
    assert none["trigger_precision"] is None and none["trigger_recall"] is None and none["ci95"]["trigger_recall"] == [None, None]
    no_truth = summarize([_ep([1, 1], None)], n_boot=0)
    assert no_truth["triggers"] == 2 and no_truth["episodes_with_truth"] == 0 and no_truth["trigger_precision"] is None


def test_localization_matches_entries_to_gold_by_label_and_distance():
    gold = (GoldLandmark("1", "chair", np.array([0.0, 0.5, 0.0])), GoldLandmark("2", "chair", np.array([3.0, 0.5, 0.0])),
            GoldLandmark("3", "bed", np.array([0.0, 0.3, 5.0])), GoldLandmark("4", "sink", np.array([9.0, 0.8, 9.0])))
    entries = (("chair", np.array([0.1, 0.5, 0.0])), ("chair", np.array([3.0, 0.5, 0.3])),
               ("bed", np.array([20.0, 0.0, 0.0])), ("table", np.array([0.0, 0.0, 0.0])))
    ep = _ep([1], [("1",)], entries=entries, gold=gold, queried=frozenset({"chair", "bed"}), calls=1, pixels=100,
             seconds=0.5, labels=2, encoder_passes=1, decoder_passes=2)
    err, unmatched, queried, never = match_entries(ep)
    assert np.allclose(err, [0.1, 0.3]) and unmatched == 2 and queried == 3 and never == 1  # the bed is 20 m off
    s = summarize([ep], n_boot=0)
    assert s["localization_error_mean"] == pytest.approx(0.2) and s["localization_error_median"] == pytest.approx(0.2)
    assert s["never_localized_share"] == pytest.approx(1 / 3)
    assert (s["segmentation_calls_per_episode"], s["segmentation_pixels_per_episode"]) == (1.0, 100.0)
    assert (s["labels_per_call"], s["encoder_passes_per_episode"], s["decoder_passes_per_episode"]) == (2.0, 1.0, 2.0)


def test_cost_model_scales_with_the_labels_prompted():
    assert call_passes(35) == (1, 35) and call_passes(2) == (1, 2) and call_passes(0) == (0, 0)
    dense = {"decisions": [{"fired": True, "relevant": [], "query": [f"c{i}" for i in range(35)], "active": ["c0"]}],
             "segmentation_calls": 1}
    inst = {"decisions": [{"fired": True, "relevant": [], "query": ["c0", "c1"], "active": ["c0"]}], "segmentation_calls": 1}
    d, i = summarize([from_block("1", dense)], n_boot=0), summarize([from_block("1", inst)], n_boot=0)
    assert (d["decoder_passes_per_episode"], i["decoder_passes_per_episode"]) == (35.0, 2.0)
    assert d["encoder_passes_per_episode"] == i["encoder_passes_per_episode"] == 1.0
    assert d["labels_prompted_per_episode"] == 35.0 and "encoder" in d["cost_model"]


def test_from_block_reads_a_row():
    block = {"segmentation_calls": 2, "segmentation_pixels": 10, "segmentation_seconds": 0.1,
             "decisions": [{"fired": True, "relevant": [4], "relevant_unlocalized": [4], "active": ["sink"]},
                           {"fired": False, "relevant": [], "relevant_unlocalized": [], "active": ["sink"]}],
             "landmarks": [{"label": "sink", "center": [1, 0, 0]}],
             "gold_landmarks": [{"id": "4", "category": "sink", "center": [1, 0, 0.5]}]}
    ep = from_block("7", block)
    assert ep.fired.tolist() == [True, False] and ep.relevant == _sets(("4",), ())
    s = summarize([ep], n_boot=0)
    assert s["trigger_precision"] == 1.0 and s["trigger_recall"] == 1.0 and s["trigger_recall_per_decision"] == 1.0
    assert s["localization_error_mean"] == pytest.approx(0.5)
    block["decisions"][1]["relevant"] = None  # no truth recorded: no P/R, not a silent 0
    assert from_block("7", block).relevant is None
