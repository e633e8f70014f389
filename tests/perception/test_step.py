"""One decision's grounding: the record's truth fields, skips and counts on bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from evaltool.agent.truth import GroundTruth, LoggedFrames
from evaltool.data.episode import SubInstruction
from evaltool.data.observation import CameraIntrinsics, TruthFrame
from evaltool.data.pose import camera_pose_habitat
from evaltool.perception.memory import LandmarkMemory, MemoryConfig
from evaltool.perception.segmenters import make_segmenter
from evaltool.perception.step import Grounding
from evaltool.perception.triggers import TRIGGERS
from evaltool.perception.visibility import VisibilityConfig, VisibilityModel
from evaltool.scenes.scene import SceneObject

K = CameraIntrinsics.from_hfov(90.0, 64, 64)


def _grounding(second: tuple[int, str], subs, *, trigger="subinstruction", reliable_count=2, depth_value=2.0):
    """A grounding over a 64 x 64 frame showing couch 1 (top left) and ``second`` (id, category) bottom
    right, and that frame without its instance image (what the loop passes; the handle serves the rest)."""
    oid, cat = second
    ids = np.full((64, 64), -1, np.int32)
    ids[10:30, 5:25] = 1
    ids[40:60, 40:60] = oid
    objs = {1: SceneObject(1, "couch", np.array([0.0, 1.0, -2.0]), np.ones(3)),
            oid: SceneObject(oid, cat, np.array([1.0, 0.5, -2.0]), np.ones(3))}
    T = camera_pose_habitat(np.array([0.0, 1.5, 0.0]), 0.0)
    frame = TruthFrame(np.full((64, 64), depth_value, np.float32), K, T, instance_ids=ids)
    truth = GroundTruth(objs, subs, None, "e1", frames=lambda object_ids=None, pad=0: frame)
    seg = make_segmenter("oracle", {"miss_rate": 0.0, "boundary_rate": 0.0, "confusion_rate": 0.0, "false_positive_rate": 0.0})
    seg.reset("e1", truth)
    vis = VisibilityModel(VisibilityConfig(min_pixels=50, miss_rate=0.0, false_alarm_rate=0.0))
    vis.reset("e1", truth)
    g = Grounding(TRIGGERS.get(trigger)(), seg, LandmarkMemory(MemoryConfig(reliable_count=reliable_count)), vis, truth,
                  (0.1, 10.0))
    return g, frame.public()


def _setup(depth_value=2.0):
    """The gold couch and a lamp that is no landmark."""
    return _grounding((3, "lamp"), (SubInstruction("Walk to the couch.", ("couch",), ("1",)),), depth_value=depth_value)


def test_record_truth_fields_and_a_correct_trigger():
    g, obs = _setup()
    r = g.step(0, 0, obs, ("couch", "bed"), ("couch", "bed"))
    assert r.fired and r.visible == (1,) and r.relevant == (1,) and r.segments == 1 and r.updated == (0,)
    assert r.pixels == 64 * 64 and g.calls == 1
    assert g.no_mask == {"bed": 1}  # a category the scene lacks: counted, not an error
    r2 = g.step(1, 3, obs, ("lamp",), ("lamp",))
    assert r2.visible == (3,) and r2.relevant == ()  # the lamp is in view but no landmark: not relevant
    s = g.summary()
    assert [d["fired"] for d in s["decisions"]] == [True, True]
    assert s["gold_landmarks"] == [{"id": "1", "category": "couch", "center": [0.0, 1.0, -2.0]}]


def test_a_mask_without_valid_depth_is_a_counted_skip_that_lifts_the_cooldown():
    g, obs = _setup(depth_value=0.0)
    r = g.step(0, 0, obs, ("couch",), ("couch",))
    assert r.fired and r.updated == () and r.skipped == {"no-valid-depth": 1}
    r = g.step(1, 1, obs, ("couch",), ("couch",))
    assert r.fired  # the unreliable localization lifted the cooldown
    assert len(g.memory) == 0 and g.memory.skips["no-valid-depth"] == 2
    g2, obs2 = _setup()
    g2.step(0, 0, obs2, ("couch",), ("couch",))
    assert not g2.step(1, 1, replace(obs2), ("couch",), ("couch",)).fired  # a good one keeps it


def _two_goals(subs):
    """The couch (gold landmark of sub-instruction 0) and a bed (gold of sub-instruction 1) both in view."""
    return _grounding((2, "bed"), subs, trigger="visibility", reliable_count=1)


def test_relevance_is_the_active_sub_instruction_only_and_the_record_keeps_the_per_decision_set():
    subs = (SubInstruction("Walk to the couch.", ("couch",), ("1",)), SubInstruction("Stop at the bed.", ("bed",), ("2",)))
    g, obs = _two_goals(subs)
    # the rules manager's query: the active couch plus the look-ahead bed
    r = g.step(0, 0, obs, ("couch", "bed"), ("couch",), ("couch", "bed"))
    assert r.active == ("couch",) and r.lookahead == ("bed",) and r.visible == (1, 2)
    assert r.relevant == (1,)  # the look-ahead bed is not relevant to the active sub-instruction
    assert r.relevant_unlocalized == (1, 2)  # the per-decision variant counts it (both not yet localized)
    assert (r.labels, r.encoder_passes, r.decoder_passes) == (2, 1, 2)  # the call prompted two labels
    r2 = g.step(1, 1, obs, ("couch", "bed"), ("couch",), ("couch", "bed"))
    # the bed's entry lies within the match radius of it: reliably localized, it leaves the variant's set;
    # (the synthetic frame puts the couch's entry 1.6 m off its centre: not localized). Relevance is unchanged
    assert r2.relevant == (1,) and r2.relevant_unlocalized == (1,)
    s = g.summary()
    assert s["relevance"] == "landmark ids" and (s["segmentation_labels"], s["encoder_passes"], s["decoder_passes"]) == (4, 2, 4)
    assert [d["relevant"] for d in s["decisions"]] == [[1], [1]] and s["decisions"][0]["lookahead"] == ["bed"]


def test_without_landmark_ids_any_visible_object_of_an_extracted_category_is_relevant():
    # a real scan: no gold landmark ids; the instruction says "sofa", the scan's object is a couch
    subs = (SubInstruction("Walk past the sofa.", ("sofa",), ()),)
    g, obs = _two_goals(subs)
    r = g.step(0, 0, obs, ("sofa",), ("sofa",))
    assert g.relevance == "category" and r.relevant == (1,)  # canonical_category("sofa") == "couch"
    assert r.judged == ("sofa",) and r.visible == (1,) and r.fired  # the stand-in judges the couch for "sofa"
    r = g.step(1, 1, obs, ("beds",), ("beds",))
    assert r.relevant == r.prompted == (2,)  # a plural falls back to its singular
    # a query that does not name the active category (a vocabulary without it): relevant, not prompted
    r = g.step(2, 2, obs, ("bed",), ("sofa",))
    assert r.relevant == (1,) and r.prompted == () and r.fired  # fired on the bed: not a correct trigger
    s = g.summary()
    assert [x["id"] for x in s["gold_landmarks"]] == ["1", "2"]  # the objects seen while relevant
    assert s["relevance"] == "category"
    from evaltool.metrics.perception import episode_metrics, from_block

    m = episode_metrics(from_block("e1", s))
    assert (m["triggers"], m["correct_triggers"], m["appearance_events"], m["triggered_events"]) == (3, 2, 3, 2)


DENSE = ("couch", "lamp", "bed", "plant")  # a stand-in for the dense vocabulary: every category asked


def test_dense_on_demand_fires_for_the_instruction_query_not_for_any_category():
    g, _ = _setup()
    frame, frames = g.truth.frame(), LoggedFrames()  # the handle serves the frame the loop is given
    g.truth.set_frames(frames)
    ids = frame.instance_ids.copy()
    ids[ids == 1] = -1  # only the lamp (no landmark) in view
    lamp_only = replace(frame, instance_ids=ids)
    r = g.step(0, 0, frames.feed(lamp_only), DENSE, ("couch",), ("couch",), ("couch",))
    assert not r.fired and r.reason == "active landmark not judged visible" and r.visible == (3,)
    r = g.step(1, 1, frames.feed(frame), DENSE, ("couch",), ("couch",), ("couch",))
    # fired for the couch; the call prompts every category and grounds the lamp too
    assert r.fired and r.relevant == (1,) and r.segments == 2 and (r.labels, r.decoder_passes) == (4, 4)
    # the old reading (the trigger judged every dense label) fires on the lamp alone
    g_old, _ = _setup()
    g_old.truth.set_frames(frames)
    assert g_old.step(0, 0, frames.feed(lamp_only), DENSE, ("couch",), ("couch",)).fired


def test_dense_on_demand_cooldown_is_per_instruction_query_and_restarts_with_a_new_one():
    subs = (SubInstruction("Walk to the couch.", ("couch",), ("1",)), SubInstruction("Stop at the bed.", ("bed",), ("2",)))
    g, obs = _grounding((2, "bed"), subs, reliable_count=5)  # nothing becomes reliable: only the cooldown holds it
    assert g.step(0, 0, obs, DENSE, ("couch",), ("couch",), ("couch",)).fired
    r = g.step(1, 1, obs, DENSE, ("couch",), ("couch",), ("couch",))
    assert not r.fired and r.reason == "cooldown: last grounding at decision 0"
    r = g.step(2, 2, obs, DENSE, ("bed",), ("bed",), ("bed",))  # the next sub-goal: a new query, no cooldown
    assert r.fired and r.relevant == (2,)
    # the old reading: one query for the whole episode, so the cooldown stays on at the new sub-goal
    g_old, obs = _grounding((2, "bed"), subs, reliable_count=5)
    g_old.step(0, 0, obs, DENSE, ("couch",), ("couch",))
    g_old.step(1, 1, obs, DENSE, ("couch",), ("couch",))
    assert not g_old.step(2, 2, obs, DENSE, ("bed",), ("bed",)).fired
