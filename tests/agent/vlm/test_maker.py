from __future__ import annotations

import json
from types import SimpleNamespace as NS

import numpy as np
import pytest

from evaltool.agent.decision import DECISION_MAKERS
from evaltool.agent.vlm.maker import VLMMakerConfig
from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError, RegistryError, VLMError
from tests.agent.test_language_rules import JUNCTION, sub
from tests.agent.vlm.server import ScriptedServer, completion

KEY = "sk-maker-SECRET-987"


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv("EVALTOOL_TEST_KEY", KEY)


def _maker(srv, tmp_path, **client):
    c = {"base_url": srv.base_url, "model": "m", "api_key_env": "EVALTOOL_TEST_KEY", "cache_mode": "off",
         "cache_dir": str(tmp_path / "cache"), "backoff_s": 0.0, "timeout_s": 5.0, **client}
    cfg = build_dataclass(VLMMakerConfig, {"client": c, "max_frames": 2}, where="decision_maker_config")
    m = DECISION_MAKERS.get("vlm")(cfg)
    m.reset(None)
    return m


def _ctx(frames=3):
    subs = (sub("Turn left at the couch.", ["couch"], "turn", "at", "left"), sub("Stop by the lamp.", ["lamp"], "stop", "by"))
    state = NS(progress=NS(active=0, completed=frozenset(), n=2), query=("couch",),
               landmarks=(NS(label="couch", center=np.array([0.0, 0.0, -0.8])),),
               frames=tuple(NS(rgb=np.full((6, 8, 3), 10 * i, np.uint8)) for i in range(frames)))
    return NS(task=NS(sub_goals=subs, instruction="Turn left at the couch. Stop by the lamp."), state=state,
              index=0, step=0, agent_plane=np.zeros(2), heading=0.0, candidates=JUNCTION, omap=None,
              bev=lambda: np.full((16, 16, 3), 200, np.uint8), truth=None)


def _reply(cand, **kw):
    return (200, completion(json.dumps({"candidate": cand, "rationale": "r", "subinstruction_done": False,
                                        "stop": False, **kw})))


def test_good_reply_with_bev_frames_progress_and_candidates(tmp_path):
    with ScriptedServer([_reply(3, subinstruction_done=True)]) as srv:
        m = _maker(srv, tmp_path)
        d = m.decide(_ctx())
    assert (d.candidate_id, d.stop, d.subinstruction_complete, d.rationale) == (3, False, True, "r")
    parts = srv.requests[0]["messages"][1]["content"]
    assert sum(p["type"] == "image_url" for p in parts) == 1 + 2  # BEV + max_frames of the 3 frames
    text = parts[0]["text"]
    assert "[current] 1. Turn left at the couch." in text and "[next] 2. Stop by the lamp." in text
    assert "1: frontier, 0.8 m ahead, 4.0 m left" in text and "couch: 0.8 m ahead, 0.0 m left" in text
    assert m.last_cache_key and m.episode_stats()["vlm_requests"] == 1


def test_invalid_candidate_id_gets_one_repair(tmp_path):
    with ScriptedServer([_reply(42), _reply(2)]) as srv:
        m = _maker(srv, tmp_path)
        d = m.decide(_ctx())
    assert d.candidate_id == 2 and len(srv.requests) == 2
    second = srv.requests[1]["messages"]
    assert second[-2]["role"] == "assistant" and "candidate 42 is not offered" in second[-1]["content"]
    assert m.episode_stats()["vlm_repairs"] == 1 and m.episode_stats()["vlm_fallbacks"] == 0


def test_malformed_json_twice_is_a_recorded_failure_and_the_fallback_decides(tmp_path):
    with ScriptedServer([(200, completion("I would go left")), (200, completion('{"candidate": "left"'))]) as srv:
        m = _maker(srv, tmp_path)
        d = m.decide(_ctx())
    assert d.candidate_id == 1 and d.subinstruction_complete  # language-rules: turn left at the couch
    assert "invalid after one repair" in d.rationale and "fallback language-rules" in d.rationale
    s = m.episode_stats()
    assert (s["vlm_requests"], s["vlm_repairs"], s["vlm_failures"], s["vlm_fallbacks"]) == (2, 1, 1, 1)


def test_500_then_200(tmp_path):
    with ScriptedServer([(500, {"error": "x"}), _reply(0)]) as srv:
        m = _maker(srv, tmp_path)
        assert m.decide(_ctx()).candidate_id == 0
    assert m.episode_stats()["vlm_retries"] == 1


def test_timeout_of_a_server_that_answered_before_falls_back_without_a_crash(tmp_path):
    with ScriptedServer([_reply(0)], default=("sleep", 0.6, _reply(0))) as srv:
        m = _maker(srv, tmp_path, timeout_s=0.15, max_retries=1)
        assert m.decide(_ctx()).candidate_id == 0
        d = m.decide(_ctx())
    assert d.candidate_id == 1 and "VLM request failed" in d.rationale and "no reply within" in d.rationale
    assert KEY not in d.rationale


def test_stop_reply(tmp_path):
    with ScriptedServer([_reply(None, stop=True)]) as srv:
        d = _maker(srv, tmp_path).decide(_ctx())
    assert d.stop and d.candidate_id is None


def test_record_then_replay_only_same_decisions_zero_requests(tmp_path):
    script = [_reply(3), _reply(99), _reply(4), _reply(1, subinstruction_done=True)]
    ctxs = [_ctx(frames=k) for k in (0, 1, 2)]
    with ScriptedServer(script) as srv:
        rec = _maker(srv, tmp_path, cache_mode="record")
        first = [rec.decide(c) for c in ctxs]
        n = len(srv.requests)
        rep = _maker(srv, tmp_path, cache_mode="replay-only")
        again = [rep.decide(c) for c in ctxs]
        assert len(srv.requests) == n == 4
    assert first == again and [d.candidate_id for d in again] == [3, 4, 1]
    assert rep.episode_stats()["vlm_requests"] == 0 and rep.episode_stats()["vlm_cached"] == 4
    assert all(KEY not in p.read_text() for p in (tmp_path / "cache").rglob("*.json"))
    with pytest.raises(VLMError, match="replay-only"):  # a new request is a miss, not a fallback
        rep.decide(_ctx(frames=3))


def test_dry_run_sends_nothing_and_prices_the_request(tmp_path):
    with ScriptedServer() as srv:
        m = _maker(srv, tmp_path, prices={"m": {"input": 1.0, "output": 2.0}}, image_tokens=100, max_tokens=50)
        m = DECISION_MAKERS.get("vlm")(VLMMakerConfig(client=m.config.client, max_frames=2, dry_run=True))
        m.reset(None)
        d = m.decide(_ctx())
        assert not srv.requests
    s = m.episode_stats()
    assert d.candidate_id == 1 and s["vlm_est_requests"] == 1 and s["vlm_est_completion_tokens"] == 50
    assert s["vlm_est_prompt_tokens"] > 300  # 3 images of 100 + the text
    assert s["vlm_est_cost_usd"] == pytest.approx((s["vlm_est_prompt_tokens"] * 1.0 + 50 * 2.0) / 1e6)


@pytest.mark.parametrize("raw,msg", [({"fallback": "oracle"}, "non-privileged"), ({"fallback": "vlm"}, "non-privileged"),
                                     ({"max_frames": -1}, "max_frames"), ({"fallback": "nope"}, "unknown decision maker")])
def test_bad_maker_config(raw, msg):
    with pytest.raises(RegistryError if "unknown" in msg else ConfigError, match=msg):
        build_dataclass(VLMMakerConfig, {"client": {"model": "m"}, **raw}, where="decision_maker_config")
