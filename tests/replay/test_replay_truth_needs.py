"""A replay strategy whose components need ground truth the log lacks: one clear failed row naming them."""

from __future__ import annotations

import pytest

from evaltool.replay import replay_logs, strategy_from_mapping


@pytest.fixture(scope="module")
def robot_log(shared_data, tmp_path_factory):
    from evaltool.logs.importer import import_log

    out = tmp_path_factory.mktemp("rs-needs") / "rs.mcap"
    import_log(shared_data / "logs" / "realsense_d435_single_depth_color_640x480.bag", "realsense", "walk to the desk", out)
    return out


@pytest.mark.bad_input("inputs", "library")
@pytest.mark.parametrize(("config", "named"), [
    ({"segmenter": "box", "schedule": "periodic"}, "box"),  # box over the oracle's masks reads instance images
    ({"segmenter": "oracle", "schedule": "periodic"}, "oracle"),
    ({"segmenter": "box", "segmenter_config": {"base": "oracle"}, "trigger": "visibility"}, "box, visibility stand-in"),
])
def test_a_privileged_segmenter_without_the_logs_truth_is_a_failed_row(robot_log, config, named):
    strategy = strategy_from_mapping({"decisions": False, "policy_config": {"candidate_set": "frontier+front", **config}},
                                     label="needs")
    res = replay_logs([robot_log], [strategy])
    assert res.rows[0]["status"] != "ok" and len(res.failed) == 1
    assert f"privileged component(s) {named} need the log's ground truth" in res.failed[0]["error"]
