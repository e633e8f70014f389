from __future__ import annotations

import json
from types import SimpleNamespace as NS

import numpy as np
import pytest

from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.agent.vlm.visibility import VLMVisibilityJudge
from evaltool.errors import PerceptionError
from tests.agent.vlm.server import ScriptedServer, completion

OBS = NS(rgb=np.full((8, 8, 3), 90, np.uint8))


def _judge(srv):
    return VLMVisibilityJudge(VLMClientConfig(base_url=srv.base_url, model="m", api_key_env="", cache_mode="off",
                                              cache_dir="", backoff_s=0.0, max_retries=0))


def test_judges_the_labels_the_model_sees_with_the_frame():
    reply = {"labels": ["Couch", "tv"], "visible": True, "ground": True}
    with ScriptedServer([(200, completion(json.dumps(reply)))]) as srv:
        j = _judge(srv)
        assert j.judge(OBS, ["couch", "lamp"]) == {"couch": True, "lamp": False}
        parts = srv.requests[0]["messages"][1]["content"]
        assert "couch, lamp" in parts[0]["text"] and parts[1]["type"] == "image_url"
    assert j.last_ground


def test_invalid_twice_or_a_failed_request_judges_nothing_visible():
    with ScriptedServer([(200, completion("yes")), (200, completion('{"labels": "couch"}')), (500, {})]) as srv:
        j = _judge(srv)
        assert j.judge(OBS, ["couch"]) == {"couch": False}
        assert j.judge(OBS, ["couch"]) == {"couch": False}
    assert j.failures == 2


def test_needs_rgb_and_holds_no_truth():
    with ScriptedServer() as srv:
        j = _judge(srv)
        with pytest.raises(PerceptionError, match="RGB"):
            j.judge(NS(rgb=None), ["couch"])
        assert j.judge(OBS, []) == {} and not srv.requests
        assert not j.privileged and not hasattr(j, "visible")  # the truth for P/R is the stand-in's, held apart
