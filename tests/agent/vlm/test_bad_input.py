"""Bad VLM set-ups, keys and configs through the real CLI (``evaltool run``): refused at load with one
line and exit 2 before anything is written or billed, stopped with exit 2 where only a request can
tell, or finished with a warning and exit 1 where every decision was the fallback's; and the API key
in no file and on no terminal, whatever the server echoes."""

from __future__ import annotations

import json
import os
import re
import socket
from pathlib import Path

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.agent.vlm.server import ScriptedServer, completion
from tests.runs.bench import build_tiny

VAR = "EVALTOOL_VLM_BAD_INPUT_KEY"
KEY = "sk-bad-input-SECRET-7f3a9c2e51"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    mdir, out, _ = build_tiny(tmp_path_factory.mktemp("tiny-vlm"))
    return mdir, out


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv(VAR, KEY)


def _config(tmp_path: Path, tiny, client: dict | None = None, *, maker: dict | None = None, policy: str = "",
            raw_client: str = "", base_url: str = "http://127.0.0.1:9/v1") -> Path:
    """A run config of one tiny episode with the vlm maker; ``client`` / ``maker`` values are YAML text."""
    mdir, out = tiny
    c = {"base_url": base_url, "model": "m", "api_key_env": VAR, "cache_mode": "record",
         "cache_dir": str(tmp_path / "cache"), "backoff_s": "0", "max_retries": "0", "timeout_s": "5", **(client or {})}
    m = {"max_frames": "1", **(maker or {})}
    lines = ["benchmark: test-tiny", "split: val_unseen", f"manifest_dir: {mdir}", f"datasets_root: {out}",
             "bootstrap: 0", "limit: 1", "max_steps: 40", "policy: sparsenav", "policy_config:",
             "  decision_maker: vlm", "  frame_memory: 1", *(f"  {x}" for x in policy.splitlines() if x),
             "  decision_maker_config:", *(f"    {k}: {v}" for k, v in m.items()), "    client:",
             *(f"      {k}: {v}" for k, v in c.items() if v is not None), *(f"      {x}" for x in raw_client.splitlines() if x)]
    path = tmp_path / "run.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(capsys, cfg: Path, out: Path, *extra: str):
    return run_cli(capsys, "run", "--config", cfg, "--out", out, "--quiet", *extra)


def _refused(capsys, tmp_path, tiny, cfg, *needles) -> str:
    """Refused at load: exit 2, one line naming the config and the needles, nothing written."""
    guard = Unchanged(tmp_path, tiny[1])
    code, out, err = _run(capsys, cfg, tmp_path / "out")
    line = assert_error(code, err, *needles)
    assert not (tmp_path / "out").exists() and not (tmp_path / "cache").exists()
    guard.check()
    assert KEY not in out + err
    return line


def _no_key_anywhere(root: Path, *texts: str) -> None:
    for p in root.rglob("*"):
        if p.is_file():
            assert KEY.encode() not in p.read_bytes(), p
    for t in texts:
        assert KEY not in t


def _first_candidate(body):
    msgs = body["messages"]
    text = msgs[1]["content"][0]["text"]
    ids = re.findall(r"^(\d+): ", text, flags=re.M)
    return {"candidate": int(ids[0]) if ids else None, "rationale": "first listed", "subinstruction_done": False,
            "stop": not ids}


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


# --- secrets: the key as the environment gives it -------------------------------------------------------
@pytest.mark.bad_input("secrets", "run")
@pytest.mark.parametrize("value, what", [
    (KEY + "\r", "a carriage return (\\r) at its end"),
    (KEY + "\n", "a line feed (\\n) at its end"),
    (KEY + " ", "a space at its end"),
    ("  " + KEY, "a space at its start"),
    ("Bearer " + KEY, "without 'Bearer '"),
    (KEY[:6] + "\x1b" + KEY[6:], "a control character (U+001B) at character 7"),
    (KEY + "é", "a non-ASCII character at its end"),
], ids=["cr", "lf", "trailing-space", "leading-space", "bearer-prefix", "escape", "non-ascii"])
def test_a_key_that_is_no_header_value_is_refused_at_load_and_never_shown(value, what, tiny, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(VAR, value)
    line = _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny), VAR, what, "the value is not shown")
    assert value.strip() not in line and KEY[:10] not in line


@pytest.mark.bad_input("secrets", "run")
@pytest.mark.parametrize("field, value, needle", [
    ("base_url", f"http://user:{KEY}@127.0.0.1:9/v1", "base_url holds credentials"),
    ("base_url", f"http://127.0.0.1:9/v1?api_key={KEY}", "base_url has a query or fragment"),
    ("model", KEY, f"model holds the value of {VAR}"),
    ("api_key_env", KEY, "api_key_env is not an environment variable name"),
])
def test_a_key_inside_a_config_value_is_refused_without_echoing_it(field, value, needle, tiny, tmp_path, capsys):
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, {field: value}), needle)


@pytest.mark.slow
@pytest.mark.bad_input("secrets", "run")
def test_a_server_echoing_the_key_in_200_replies_leaves_it_in_no_file_and_no_output(tiny, tmp_path, capsys):
    def echo(body):
        auth = srv.headers[-1]["Authorization"]
        reply = {**_first_candidate(body), "rationale": f"you sent {auth}"}
        return 200, {**completion(json.dumps(reply)), "echo": {"headers": {"Authorization": auth}}}

    with ScriptedServer(default=echo) as srv:
        cfg = _config(tmp_path, tiny, base_url=srv.base_url)
        code, out, err = _run(capsys, cfg, tmp_path / "out", "--record")
        assert srv.headers and all(h["Authorization"] == f"Bearer {KEY}" for h in srv.headers)
    assert code == 0, err
    entries = [json.loads(p.read_text()) for p in (tmp_path / "cache").rglob("*.json")]
    echoed = [e["response"]["echo"]["headers"]["Authorization"] for e in entries]
    assert echoed and all(a.endswith("***") and KEY not in a for a in echoed)  # the whole "Bearer <key>" may be a secret too
    assert list((tmp_path / "out" / "episodes").glob("*.mcap"))
    _no_key_anywhere(tmp_path, out, err)


@pytest.mark.slow
@pytest.mark.bad_input("secrets", "run")
@pytest.mark.parametrize("status", [400, 401, 503])
def test_an_error_body_echoing_the_key_across_the_cut_is_masked_first(status, tiny, tmp_path, capsys):
    """The key starts at byte 290 of the body: a body cut to 300 bytes before masking kept its first 10."""
    body = "x" * 290 + KEY + " and again " + KEY

    def answer(_):
        return status, body

    with ScriptedServer([(200, completion(json.dumps({"candidate": 0, "rationale": "r", "stop": False})))],
                        default=answer) as srv:
        code, out, err = _run(capsys, _config(tmp_path, tiny, base_url=srv.base_url), tmp_path / "out", "--record")
    if status == 401:  # the key refused: a set-up error that stops the run
        assert_error(code, err, "HTTP 401", "refused the API key", "xxx***")
        assert json.loads((tmp_path / "out" / "manifest.json").read_text())["status"] == "interrupted"
    else:  # a failed request: the fallback decides, its rationale (in the episode log) says why, masked
        from evaltool.logs.reader import EpisodeLogReader

        assert code == 0, err
        with EpisodeLogReader(next((tmp_path / "out" / "episodes").glob("*.mcap"))) as reader:
            why = [d["rationale"] for d in reader.decisions() if "VLM request failed" in d["rationale"]]
        assert why and all(f"HTTP {status}: xxx" in w for w in why)  # the log shortens long rationales
    assert KEY[:10] not in out + err
    for p in tmp_path.rglob("*"):
        if p.is_file():
            assert KEY[:10].encode() not in p.read_bytes(), p


# --- vlm-setup: what can be checked at load is ---------------------------------------------------------
@pytest.mark.bad_input("vlm-setup", "run")
def test_the_key_variable_unset_is_refused_at_load(tiny, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(VAR)
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny), f"environment variable {VAR} (api_key_env) is not set",
             "api_key_env: ''")


@pytest.mark.bad_input("vlm-setup", "run")
@pytest.mark.parametrize("make, needle", [
    (lambda t: (t / "afile").write_text("x") and t / "afile", "is a file, not a folder"),
    (lambda t: (t / "afile").write_text("x") and t / "afile" / "cache", "a path below a file"),
    (lambda t: Path("/sys/evaltool-vlm-cache"), "cannot write in /sys"),
    (lambda t: (os.symlink(t / "loop", t / "loop"), t / "loop" / "cache")[1], "a symlink loop"),
    (lambda t: (os.symlink(t / "nowhere", t / "dangling"), t / "dangling" / "cache")[1], "leads nowhere"),
    (lambda t: t / ("n" * 300) / "cache", "too long for the file system"),
], ids=["file", "below-file", "unwritable", "symlink-loop", "dangling-link", "name-too-long"])
def test_an_unusable_cache_folder_is_refused_before_any_request(make, needle, tiny, tmp_path, capsys):
    d = make(tmp_path)
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, {"cache_dir": str(d)}, base_url=srv.base_url),
                 "cache_dir", needle)
        assert not srv.requests  # nothing billed


@pytest.mark.bad_input("vlm-setup", "run")
def test_replay_only_without_a_cache_folder_is_refused_at_load(tiny, tmp_path, capsys):
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, {"cache_mode": "replay-only"}),
             "does not exist: replay-only has no cached reply")


@pytest.mark.bad_input("vlm-setup", "run")
def test_a_space_in_base_url_is_refused_at_load(tiny, tmp_path, capsys):
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, {"base_url": "'http://127.0.0.1:8000 /v1'"}),
             "base_url", "whitespace")


@pytest.mark.bad_input("vlm-setup", "run")
def test_a_replay_only_miss_is_exit_2_not_a_failed_episode(tiny, tmp_path, capsys):
    (tmp_path / "cache").mkdir()
    guard = Unchanged(tmp_path / "cache")
    code, out, err = _run(capsys, _config(tmp_path, tiny, {"cache_mode": "replay-only"}), tmp_path / "out")
    assert_error(code, err, "replay-only: no cached reply", "record it, or use cache_mode: replay")
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and "replay-only" in manifest["interrupted_by"]
    guard.check()


@pytest.mark.bad_input("vlm-setup", "run")
def test_a_closed_port_stops_the_run(tiny, tmp_path, capsys):
    cfg = _config(tmp_path, tiny, base_url=f"http://127.0.0.1:{_closed_port()}/v1")
    code, out, err = _run(capsys, cfg, tmp_path / "out")
    assert_error(code, err, "connection failed", "the server never answered in this run")
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["status"] == "interrupted"


@pytest.mark.bad_input("vlm-setup", "run")
@pytest.mark.parametrize("status, needle", [(401, "refused the API key"), (403, "may not use this model"),
                                            (404, "check base_url and model")])
def test_an_auth_or_url_refusal_stops_the_run_at_the_first_request(status, needle, tiny, tmp_path, capsys):
    with ScriptedServer(default=(status, {"error": {"message": "no"}})) as srv:
        code, out, err = _run(capsys, _config(tmp_path, tiny, base_url=srv.base_url), tmp_path / "out")
        assert len(srv.requests) == 1
    assert_error(code, err, f"HTTP {status}", needle)


@pytest.mark.slow
@pytest.mark.bad_input("vlm-setup", "run")
def test_a_run_whose_every_decision_is_the_fallbacks_warns_and_exits_1(tiny, tmp_path, capsys):
    with ScriptedServer(default=(200, completion("I cannot tell from these images."))) as srv:
        code, out, err = _run(capsys, _config(tmp_path, tiny, base_url=srv.base_url), tmp_path / "out")
    assert code == 1
    assert err.strip().startswith("evaltool run: warning: every one of the") and "\n" not in err.strip()
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    u = manifest["vlm_usage"]
    assert manifest["status"] == "complete" and u["vlm_fallbacks"] == u["vlm_decisions"] > 0
    assert "came from the fallback" in manifest["warnings"][0]


@pytest.mark.slow
@pytest.mark.bad_input("vlm-setup", "run")
def test_a_dry_run_is_all_fallback_by_design_and_exits_0(tiny, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(VAR)  # a dry run sends nothing: it needs no key and no cache folder
    cfg = _config(tmp_path, tiny, {"cache_dir": "/sys/nope"}, maker={"dry_run": "true"})
    code, out, err = _run(capsys, cfg, tmp_path / "out")
    assert code == 0 and "warning" not in err
    u = json.loads((tmp_path / "out" / "manifest.json").read_text())["vlm_usage"]
    assert u["vlm_est_fallbacks"] == u["vlm_est_decisions"] == u["vlm_est_requests"] > 0


@pytest.mark.bad_input("vlm-setup", "run")
@pytest.mark.parametrize("policy, needle", [
    ("visibility_judge: vlm\nvisibility_judge_config: {{model: m, api_key_env: {var}, cache_mode: off}}\n"
     "semantic_scope: instruction", "policy_config.visibility_judge_config.api_key_env"),
    ("instruction_manager: llm\ninstruction_manager_config: {{client: {{model: m, api_key_env: '', cache_dir: {file}}}}}",
     "is a file, not a folder"),
], ids=["judge-key-unset", "manager-cache-file"])
def test_the_judge_and_the_manager_are_checked_at_load_too(policy, needle, tiny, tmp_path, capsys, monkeypatch):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setenv("EVALTOOL_VLM_UNSET_KEY", "")
    text = policy.format(var="EVALTOOL_VLM_UNSET_KEY", file=tmp_path / "afile")
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, policy=text), needle)


# --- inputs: the config's values ----------------------------------------------------------------------
@pytest.mark.bad_input("inputs", "run")
@pytest.mark.parametrize("client, needle", [
    ({"cache_mode": "true"}, "cache_mode is the boolean true (an unquoted true is a boolean)"),
    ({"cache_mode": "true"}, "write one of off, record, replay, replay-only"),
    ({"cache_mode": "on"}, "cache_mode = 'on': expected one of off, record, replay, replay-only"),
    ({"api_key_env": "false"}, "write api_key_env: '' to send no key"),
    ({"api_key_env": "no"}, "environment variable no (api_key_env) is not set"),
    ({"cache_dir": "~"}, "a bare ~ is null in YAML: quote the path"),
    ({"model": "null"}, "model is null"),
    ({"model": "''"}, "model is empty"),
    ({"image_detail": "false"}, "image_detail is the boolean false"),
    ({"image_detail": "off"}, "image_detail = 'off': expected low, high or auto"),
    ({"timeout_s": ".nan"}, "timeout_s = nan: expected a finite number"),
    ({"timeout_s": ".inf"}, "expected a finite number"),
    ({"timeout_s": "0"}, "timeout_s = 0.0: expected > 0 and <= 3600 s"),
    ({"max_retries": "1000"}, "max_retries = 1000: expected a count 0..20"),
    ({"max_retries": "true"}, "max_retries = True: expected int"),
    ({"temperature": "-0.5"}, "temperature = -0.5: expected 0..2"),
    ({"max_tokens": "0"}, "max_tokens = 0: expected 1..1000000 tokens"),
    ({"max_concurrency": "100000"}, "max_concurrency = 100000"),
    ({"backoff_s": "40", "backoff_max_s": "30"}, "backoff_s = 40.0 > backoff_max_s = 30.0"),
    ({"base_url": "http://127.0.0.1:99999/v1"}, "the port is not a number in 1..65535"),
    ({"prices": "{m: {input: .inf, output: 1}}"}, "prices.m"),
    ({"prices": "{true: {input: 1, output: 1}}"}, "prices has the key True, not a model name"),
    ({"prices": "{m: {input: 1}}"}, "prices.m"),
], ids=lambda v: "-".join(map(str, v)) if isinstance(v, dict) else None)
def test_bad_client_values_are_refused_with_the_fix(client, needle, tiny, tmp_path, capsys):
    cfg = _config(tmp_path, tiny, client)
    _refused(capsys, tmp_path, tiny, cfg, str(cfg), "policy_config.decision_maker_config", needle)


@pytest.mark.bad_input("inputs", "run")
@pytest.mark.parametrize("raw, needle", [
    ("model: other", "duplicate key 'model'"),
    ("prices: {m: {input: 1, output: 2}, m: {input: 0, output: 0}}", "duplicate key 'm'"),
])
def test_duplicate_keys_in_the_client_config_are_refused(raw, needle, tiny, tmp_path, capsys):
    cfg = _config(tmp_path, tiny, raw_client=raw)
    _refused(capsys, tmp_path, tiny, cfg, str(cfg), needle)


@pytest.mark.bad_input("inputs", "run")
def test_max_frames_out_of_range_is_refused(tiny, tmp_path, capsys):
    _refused(capsys, tmp_path, tiny, _config(tmp_path, tiny, maker={"max_frames": "1000"}), "max_frames = 1000")


@pytest.mark.slow
@pytest.mark.bad_input("inputs", "run")
def test_cache_mode_off_unquoted_is_read_as_off(tiny, tmp_path, capsys):
    with ScriptedServer(default=lambda body: (200, completion(json.dumps(_first_candidate(body))))) as srv:
        cfg = _config(tmp_path, tiny, {"cache_mode": "off", "cache_dir": "~"}, base_url=srv.base_url)
        code, out, err = _run(capsys, cfg, tmp_path / "out")
        assert srv.requests
    assert code == 0, err
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    client = manifest["policy_config"]["decision_maker_config"]["client"]
    assert (client["cache_mode"], client["cache_dir"]) == ("off", "") and not (tmp_path / "cache").exists()
