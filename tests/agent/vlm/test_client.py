from __future__ import annotations

import json
import os

import numpy as np
import pytest

from evaltool.agent.vlm.cache import ResponseCache, request_key
from evaltool.agent.vlm.client import ChatClient, user_message
from evaltool.agent.vlm.config import VLMClientConfig
from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError, VLMError
from tests.agent.vlm.server import ScriptedServer, completion

KEY = "sk-test-SECRET-0123456789"


def _cfg(server, tmp_path, **kw):
    base = {"base_url": server.base_url, "model": "test-model", "api_key_env": "EVALTOOL_TEST_KEY",
            "cache_mode": "off", "cache_dir": str(tmp_path / "cache"), "backoff_s": 0.0, "timeout_s": 5.0,
            "prices": {"test-model": {"input": 2.0, "output": 8.0}}}
    base.update(kw)
    return VLMClientConfig(**base)


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv("EVALTOOL_TEST_KEY", KEY)


def _msgs(text="hello", images=()):
    return [{"role": "system", "content": "sys"}, user_message(text, list(images))]


def test_good_reply_sends_key_header_and_counts_tokens_and_cost(tmp_path):
    with ScriptedServer([(200, completion('{"a": 1}', 1000, 250))]) as srv:
        client = ChatClient(_cfg(srv, tmp_path))
        r = client.complete(_msgs())
    assert r.text == '{"a": 1}' and not r.from_cache
    assert srv.headers[0]["Authorization"] == f"Bearer {KEY}"
    assert srv.requests[0]["model"] == "test-model" and srv.requests[0]["temperature"] == 0.0
    assert srv.requests[0]["response_format"] == {"type": "json_object"}
    u = client.usage
    assert (u.requests, u.prompt_tokens, u.completion_tokens) == (1, 1000, 250)
    assert u.cost_usd == pytest.approx((1000 * 2.0 + 250 * 8.0) / 1e6)


def test_request_carries_images_as_png_data_urls(tmp_path):
    img = np.zeros((8, 6, 3), np.uint8)
    img[2, 3] = (255, 0, 0)
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        ChatClient(_cfg(srv, tmp_path)).complete(_msgs("look", [img, img[:4]]))
    import base64

    import cv2

    parts = srv.requests[0]["messages"][1]["content"]
    urls = [p["image_url"]["url"] for p in parts if p["type"] == "image_url"]
    assert len(urls) == 2 and all(u.startswith("data:image/png;base64,") for u in urls)
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(urls[0].split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (8, 6, 3) and tuple(decoded[2, 3]) == (0, 0, 255)  # BGR of red


def test_500_then_200_is_retried(tmp_path):
    waits = []
    with ScriptedServer([(500, {"error": "boom"}), (429, {"error": "slow down"}), (200, completion("{}"))]) as srv:
        client = ChatClient(_cfg(srv, tmp_path, backoff_s=0.5), sleep=waits.append)
        assert client.complete(_msgs()).text == "{}"
    assert len(srv.requests) == 3 and client.usage.retries == 2 and client.usage.requests == 1
    assert waits == [0.5, 1.0]  # exponential backoff


def test_retry_after_header_is_capped(tmp_path):
    waits = []
    with ScriptedServer([(503, {"error": "x"}), (200, completion("{}"))]) as srv:
        client = ChatClient(_cfg(srv, tmp_path, backoff_s=0.1, backoff_max_s=2.0), sleep=waits.append)
        client._wait(0, "60")
    assert waits == [2.0]


def test_timeout_is_retried_then_one_clear_error(tmp_path):
    with ScriptedServer(default=("sleep", 1.0, (200, completion("{}")))) as srv:
        client = ChatClient(_cfg(srv, tmp_path, timeout_s=0.2, max_retries=1))
        with pytest.raises(VLMError, match=r"failed after 2 tries; last: no reply within 0.2 s"):
            client.complete(_msgs())
    assert len(srv.requests) == 2 and client.usage.failures == 1


def test_4xx_is_not_retried_and_the_key_is_redacted(tmp_path):
    with ScriptedServer([(401, {"error": f"invalid key {KEY}"})]) as srv:
        client = ChatClient(_cfg(srv, tmp_path))
        with pytest.raises(VLMError) as exc:
            client.complete(_msgs())
    assert len(srv.requests) == 1 and "HTTP 401" in str(exc.value)
    assert KEY not in str(exc.value) and "***" in str(exc.value)


def test_missing_key_variable_is_one_line(tmp_path, monkeypatch):
    monkeypatch.delenv("EVALTOOL_TEST_KEY")
    with ScriptedServer() as srv, pytest.raises(VLMError, match="EVALTOOL_TEST_KEY .* is not set"):
        ChatClient(_cfg(srv, tmp_path)).complete(_msgs())


def test_not_a_completion_is_an_error(tmp_path):
    with ScriptedServer([(200, "<html>proxy</html>")]) as srv, pytest.raises(VLMError, match="not a chat completion"):
        ChatClient(_cfg(srv, tmp_path)).complete(_msgs())


def test_record_then_replay_only_makes_no_requests_and_stores_no_key(tmp_path):
    img = np.full((4, 4, 3), 7, np.uint8)
    with ScriptedServer(default=(200, completion('{"x": 2}'))) as srv:
        rec = ChatClient(_cfg(srv, tmp_path, cache_mode="record"))
        a = rec.complete(_msgs("q", [img]))
        n = len(srv.requests)
        rep = ChatClient(_cfg(srv, tmp_path, cache_mode="replay-only"))
        b = rep.complete(_msgs("q", [img]))
        assert len(srv.requests) == n == 1
    assert (b.text, b.cache_key, b.from_cache) == (a.text, a.cache_key, True)
    assert rep.usage.requests == 0 and rep.usage.cached == 1 and rep.usage.cost_usd == 0
    files = [p for p in (tmp_path / "cache").rglob("*") if p.is_file()]
    assert len(files) == 1 and all(KEY not in p.read_text() for p in files)
    entry = json.loads(files[0].read_text())
    assert entry["key"] == a.cache_key and "base64" not in files[0].read_text()


def test_replay_only_miss_and_a_different_image_miss(tmp_path):
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        ChatClient(_cfg(srv, tmp_path, cache_mode="record")).complete(_msgs("q", [np.zeros((4, 4, 3), np.uint8)]))
        rep = ChatClient(_cfg(srv, tmp_path, cache_mode="replay-only"))
        with pytest.raises(VLMError, match="replay-only: no cached reply"):
            rep.complete(_msgs("q", [np.ones((4, 4, 3), np.uint8)]))  # one pixel value differs: another key
        assert len(srv.requests) == 1


def test_replay_calls_on_a_miss_and_stores(tmp_path):
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        c = ChatClient(_cfg(srv, tmp_path, cache_mode="replay"))
        c.complete(_msgs("a"))
        c.complete(_msgs("a"))
        c.complete(_msgs("b"))
        assert len(srv.requests) == 2 and c.usage.cached == 1 and c.cache.stats.writes == 2


def test_corrupt_entry_is_reported_and_not_used(tmp_path, caplog):
    with ScriptedServer(default=(200, completion('{"fresh": 1}'))) as srv:
        c = ChatClient(_cfg(srv, tmp_path, cache_mode="replay"))
        key = c.request_key(_msgs())
        p = c.cache.path(key)
        p.parent.mkdir(parents=True)
        p.write_text('{"key": "' + key + '", "response": {"choi')  # truncated
        with caplog.at_level("WARNING"):
            r = c.complete(_msgs())
        assert r.text == '{"fresh": 1}' and len(srv.requests) == 1
    assert c.cache.stats.corrupt == 1 and "corrupt VLM cache entry" in caplog.text
    assert json.loads(p.read_text())["key"] == key  # overwritten with a good entry


def test_key_ignores_dict_order_and_covers_params():
    m = [{"role": "user", "content": "x"}]
    assert request_key("m", m, {"a": 1, "b": 2}) == request_key("m", [{"content": "x", "role": "user"}], {"b": 2, "a": 1})
    assert request_key("m", m, {"a": 1}) != request_key("m", m, {"a": 2})
    assert request_key("m", m, {}) != request_key("n", m, {})


def test_parallel_writers_leave_one_whole_entry(tmp_path):
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    procs = [ctx.Process(target=_write_entry, args=(str(tmp_path), i)) for i in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    cache = ResponseCache(tmp_path, "replay")
    got = cache.get("ab" * 32)
    assert got is not None and got["choices"][0]["message"]["content"].startswith("writer")
    assert [p.name for p in (tmp_path / "ab").iterdir()] == ["ab" * 32 + ".json"]  # no temp files left


def _write_entry(root, i):
    c = ResponseCache(root, "record")
    for _ in range(20):
        c.put("ab" * 32, "m", [], {}, completion(f"writer {i} " + "x" * 5000))
    os._exit(0)


@pytest.mark.parametrize("field,value,msg", [
    ("base_url", "ftp://x", "http"), ("model", "", "model is empty"), ("api_key_env", "sk-abc def", "environment variable name"),
    ("timeout_s", 0, "timeout_s"), ("max_retries", -1, "max_retries"), ("max_concurrency", 0, "max_concurrency"),
    ("cache_mode", "sometimes", "cache_mode"), ("cache_dir", "", "needs cache_dir"), ("temperature", 3.0, "temperature"),
    ("prices", {"m": {"input": -1, "output": 1}}, "prices.m"), ("prices", [1], "expected a mapping"),
    ("image_detail", "max", "image_detail"),
])
def test_bad_config(field, value, msg):
    good = {"base_url": "http://127.0.0.1:1/v1", "model": "m", "cache_mode": "replay", "cache_dir": "/tmp/x"}
    with pytest.raises(ConfigError, match=msg) as exc:
        build_dataclass(VLMClientConfig, {**good, field: value}, where="client")
    if field == "api_key_env":
        assert "sk-abc" not in str(exc.value)  # a key pasted in the wrong field is not echoed


def test_unwritable_cache_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        c = ChatClient(_cfg(srv, tmp_path, cache_mode="record", cache_dir=str(blocker)))
        with pytest.raises(VLMError, match="cannot write the cache entry"):
            c.complete(_msgs())


def test_prompts_are_versioned_and_an_unknown_one_is_refused():
    from evaltool.agent.vlm.prompts import load_prompt

    for name in ("decision", "trigger", "instructions"):
        p = load_prompt(name)
        assert p.version >= 2 and p.user and p.repair and p.tag == f"{name}@v{p.version}"
    with pytest.raises(ConfigError, match="unknown prompt 'nope'; known: decision"):
        load_prompt("nope")


def test_an_error_body_is_masked_before_it_is_shortened(tmp_path):
    body = "x" * 290 + KEY + " tail"
    with ScriptedServer([(400, body)]) as srv, pytest.raises(VLMError) as exc:
        ChatClient(_cfg(srv, tmp_path)).complete(_msgs())
    assert KEY[:8] not in str(exc.value) and "xxx***" in str(exc.value)


def test_a_200_reply_echoing_the_key_is_masked_in_the_text_and_the_cache(tmp_path):
    reply = {**completion(f"Authorization: Bearer {KEY}"), "echo": {"Authorization": f"Bearer {KEY}"}}
    with ScriptedServer([(200, reply)]) as srv:
        r = ChatClient(_cfg(srv, tmp_path, cache_mode="record")).complete(_msgs(), "decision@v2")
    assert r.text == "Authorization: Bearer ***"
    (entry,) = [json.loads(p.read_text()) for p in (tmp_path / "cache").rglob("*.json")]
    assert entry["prompt"] == "decision@v2" and entry["response"]["echo"]["Authorization"] == "Bearer ***"
    assert KEY not in json.dumps(entry)


def test_a_key_broken_after_load_is_a_setup_error_that_never_shows_it(tmp_path, monkeypatch):
    from evaltool.agent.vlm.setup import VLMSetupError

    with ScriptedServer(default=(200, completion("{}"))) as srv:
        client = ChatClient(_cfg(srv, tmp_path))
        monkeypatch.setenv("EVALTOOL_TEST_KEY", KEY + "\r")
        with pytest.raises(VLMSetupError, match=r"carriage return .* at its end") as exc:
            client.complete(_msgs())
        assert not srv.requests
    assert KEY[:8] not in str(exc.value)


def test_a_reply_with_odd_usage_counts_no_tokens(tmp_path):
    reply = {**completion("{}"), "usage": {"prompt_tokens": "many", "completion_tokens": -3}}
    with ScriptedServer([(200, reply), (200, {**completion("{}"), "usage": "n/a"})]) as srv:
        c = ChatClient(_cfg(srv, tmp_path))
        c.complete(_msgs("a"))
        c.complete(_msgs("b"))
    assert (c.usage.prompt_tokens, c.usage.completion_tokens, c.usage.requests) == (0, 0, 2)


@pytest.mark.parametrize("status", [401, 403, 404])
def test_auth_and_url_refusals_are_setup_errors_without_retries(status, tmp_path):
    from evaltool.agent.vlm.setup import VLMSetupError

    with ScriptedServer(default=(status, {"error": "no"})) as srv, pytest.raises(VLMSetupError, match=f"HTTP {status}"):
        ChatClient(_cfg(srv, tmp_path, max_retries=3)).complete(_msgs())
    assert len(srv.requests) == 1
