from __future__ import annotations

import json

import pytest

from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.agent.vlm.instructions import LLMInstructionManager, LLMManagerConfig
from evaltool.errors import ConfigError, VLMError
from evaltool.perception.instructions import INSTRUCTION_MANAGERS
from tests.agent.vlm.server import ScriptedServer, completion

TEXT = "Walk past the sofa and turn left at the lamp. Stop next to the bed."
STEPS = {"steps": [{"text": "Walk past the sofa", "landmarks": ["Sofa"]}, {"text": "turn left at the lamp", "landmarks": ["lamp"]},
                   {"text": "Stop next to the bed.", "landmarks": ["bed"]}]}


def _mgr(srv, tmp_path, mode="off"):
    return LLMInstructionManager(LLMManagerConfig(VLMClientConfig(
        base_url=srv.base_url, model="m", api_key_env="", cache_mode=mode, cache_dir=str(tmp_path), backoff_s=0.0)))


def test_registered_as_llm():
    assert INSTRUCTION_MANAGERS.get("llm") is LLMInstructionManager


def test_steps_from_the_model(tmp_path):
    with ScriptedServer([(200, completion(json.dumps(STEPS)))]) as srv:
        goals = _mgr(srv, tmp_path).decompose(TEXT)
        assert TEXT in srv.requests[0]["messages"][1]["content"]
    assert [g.landmarks for g in goals] == [("sofa",), ("lamp",), ("bed",)]
    assert (goals[1].verb, goals[1].direction, goals[0].relation) == ("turn", "left", "past")


def test_bad_reply_is_repaired_once_then_rules_decide(tmp_path):
    with ScriptedServer([(200, completion("sure!")), (200, completion(json.dumps(STEPS)))]) as srv:
        assert len(_mgr(srv, tmp_path).decompose(TEXT)) == 3 and len(srv.requests) == 2
    with ScriptedServer([(200, completion("no")), (200, completion('{"steps": []}'))]) as srv:
        m = _mgr(srv, tmp_path)
        goals = m.decompose(TEXT)
    assert m.fallbacks == 1 and goals and goals[-1].landmarks == ("bed",)  # the rules manager's split


def test_record_then_replay_only(tmp_path):
    with ScriptedServer([(200, completion(json.dumps(STEPS)))]) as srv:
        a = _mgr(srv, tmp_path, "record").decompose(TEXT)
        b = _mgr(srv, tmp_path, "replay-only").decompose(TEXT)
        assert a == b and len(srv.requests) == 1
        with pytest.raises(VLMError, match="replay-only"):
            _mgr(srv, tmp_path, "replay-only").decompose("Go to the sink.")


def test_needs_a_client_config():
    with pytest.raises(ConfigError, match="needs a client config"):
        LLMInstructionManager()
