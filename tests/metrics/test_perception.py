"""Perception metrics: pooled trigger precision / recall, its bootstrap, localization matching, cost."""

from __future__ import annotations

import numpy as np
import pytest

from evaltool.metrics.perception import GoldLandmark, PerceptionEpisode, from_block, match_entries, summarize


def _ep(fired, possible, **kw):
    return PerceptionEpisode("e", np.array(fired, bool), None if possible is None else np.array(possible, bool), **kw)


def test_precision_recall_on_a_hand_built_10_decision_sequence():
    #          decision: 0  1  2  3  4  5  6  7  8  9
    fired = [1, 0, 1, 1, 0, 0, 1, 0, 1, 0]
    possible = [1, 1, 0, 1, 0, 1, 1, 0, 0, 0]
    # fired: 5; correct (fired and possible): decisions 0, 3, 6 = 3; possible: 0, 1, 3, 5, 6 = 5
    s = summarize([_ep(fired, possible)], n_boot=0)
    assert (s["triggers"], s["correct_triggers"], s["possible_triggers"]) == (5, 3, 5)
    assert s["trigger_precision"] == pytest.approx(3 / 5) and s["trigger_recall"] == pytest.approx(3 / 5)


def test_pooling_is_a_ratio_of_sums_with_an_episode_bootstrap():
    a = _ep([1, 1, 1, 1], [1, 1, 1, 1])  # 4 of 4
    b = _ep([1, 0], [0, 1])  # 0 of 1 fired correct
    s = summarize([a, b], n_boot=500, seed=3)
    assert s["trigger_precision"] == pytest.approx(4 / 5)  # not the mean of 1.0 and 0.0
    assert s["trigger_recall"] == pytest.approx(4 / 5)
    lo, hi = s["ci95"]["trigger_precision"]
    assert 0.0 <= lo < 0.8 < hi <= 1.0
    assert summarize([a, b], n_boot=500, seed=3)["ci95"] == s["ci95"]  # seeded
    none = summarize([_ep([0, 0], [0, 0])], n_boot=100)
    assert none["trigger_precision"] is None and none["trigger_recall"] is None and none["ci95"]["trigger_recall"] == [None, None]
    no_truth = summarize([_ep([1, 1], None)], n_boot=0)
    assert no_truth["triggers"] == 2 and no_truth["episodes_with_truth"] == 0 and no_truth["trigger_precision"] is None


def test_localization_matches_entries_to_gold_by_label_and_distance():
    gold = (GoldLandmark("1", "chair", np.array([0.0, 0.5, 0.0])), GoldLandmark("2", "chair", np.array([3.0, 0.5, 0.0])),
            GoldLandmark("3", "bed", np.array([0.0, 0.3, 5.0])), GoldLandmark("4", "sink", np.array([9.0, 0.8, 9.0])))
    entries = (("chair", np.array([0.1, 0.5, 0.0])), ("chair", np.array([3.0, 0.5, 0.3])),
               ("bed", np.array([20.0, 0.0, 0.0])), ("table", np.array([0.0, 0.0, 0.0])))
    ep = _ep([1], [1], entries=entries, gold=gold, queried=frozenset({"chair", "bed"}), calls=1, pixels=100, seconds=0.5)
    err, unmatched, queried, never = match_entries(ep)
    assert np.allclose(err, [0.1, 0.3]) and unmatched == 2 and queried == 3 and never == 1  # the bed is 20 m off
    s = summarize([ep], n_boot=0)
    assert s["localization_error_mean"] == pytest.approx(0.2) and s["localization_error_median"] == pytest.approx(0.2)
    assert s["never_localized_share"] == pytest.approx(1 / 3)
    assert (s["segmentation_calls_per_episode"], s["segmentation_pixels_per_episode"]) == (1.0, 100.0)


def test_from_block_reads_a_row():
    block = {"segmentation_calls": 2, "segmentation_pixels": 10, "segmentation_seconds": 0.1,
             "decisions": [{"fired": True, "relevant": [4], "active": ["sink"]},
                           {"fired": False, "relevant": [], "active": ["sink"]}],
             "landmarks": [{"label": "sink", "center": [1, 0, 0]}],
             "gold_landmarks": [{"id": "4", "category": "sink", "center": [1, 0, 0.5]}]}
    ep = from_block("7", block)
    assert ep.fired.tolist() == [True, False] and ep.possible.tolist() == [True, False]
    s = summarize([ep], n_boot=0)
    assert s["trigger_precision"] == 1.0 and s["localization_error_mean"] == pytest.approx(0.5)
    block["decisions"][1]["relevant"] = None  # no truth recorded: no P/R, not a silent 0
    assert from_block("7", block).possible is None
