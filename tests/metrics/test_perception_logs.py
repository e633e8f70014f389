"""Trigger P/R recomputed from episode logs: the paper's counts, the per-decision variant where the log has
its set, and a malformed id list as one clear line from `evaltool score RUN_DIR`."""

from __future__ import annotations

import pytest

from evaltool.logs import schemas as S
from evaltool.logs.scoring import perception_summary
from evaltool.logs.writer import EpisodeLogWriter
from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.factories import make_episode


def _log(d, triggers):
    ep = make_episode("1")
    d.mkdir(parents=True, exist_ok=True)
    with EpisodeLogWriter(d / "1.mcap") as w:
        w.write_episode(ep, 0)
        w.write_step(0, 0, ep.start_position, 0.0, None, stop=False, distance_to_goal=5.0)
        for k, t in enumerate(triggers):
            w.write_trigger(0, 0, "subinstruction", t["fired"], ["chair"], "r", decision=k, active=["chair"],
                            visible=t["relevant"], relevant=t["relevant"], relevant_unlocalized=t.get("unloc"))
    return d


def test_log_triggers_give_the_papers_counts_and_the_variant(tmp_path):
    d = _log(tmp_path / "run", [{"fired": False, "relevant": [3], "unloc": [3]}, {"fired": True, "relevant": [3], "unloc": [3]},
                                {"fired": True, "relevant": [], "unloc": []}, {"fired": False, "relevant": [3], "unloc": []}])
    s = perception_summary(d, n_boot=0)
    # chair 3 appears at 0 (triggered at 1), leaves at 2, re-appears at 3 (missed): 1 of 2 events
    assert (s["triggers"], s["correct_triggers"], s["appearance_events"], s["triggered_events"]) == (2, 1, 2, 1)
    assert (s["trigger_precision"], s["trigger_recall"]) == (0.5, 0.5)
    # per decision: possible at 0 and 1 (chair 3 localized after the call), correct at 1
    assert (s["possible_triggers_per_decision"], s["trigger_recall_per_decision"]) == (2, 0.5)


@pytest.mark.bad_input("integrity", "score")
@pytest.mark.parametrize("bad", [5, ["3"], [True], "3"])
def test_a_malformed_relevant_list_is_one_line(tmp_path, capsys, bad):
    d = _log(tmp_path / "run", [{"fired": True, "relevant": [3]}])
    ep = make_episode("1")
    with EpisodeLogWriter(d / "1.mcap") as w:  # rewrite with a hand-made trigger record
        w.write_episode(ep, 0)
        w.write_step(0, 0, ep.start_position, 0.0, None, stop=False, distance_to_goal=5.0)
        w._write_small(S.TRIGGER, 0, {"timestamp": S.foxglove_time(0), "step_index": 0, "fired": True, "query": ["chair"],
                                      "relevant": bad})
    keep = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "score", d, "--bootstrap", "0")
    assert_error(code, err, "1.mcap", "/perception/trigger message 0", "relevant", "expected a list of object ids")
    keep.check()
