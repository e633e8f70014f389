"""The vlm maker in a real run: a local server decides, the run folder records keys and usage, no API key
is written anywhere, and a replay-only rerun reproduces the predictions with zero requests."""

from __future__ import annotations

import json
import re

import pytest

from evaltool.runs.config import RecordConfig, RunConfig
from evaltool.runs.runner import run_benchmark
from tests.agent.vlm.server import ScriptedServer, completion

KEY = "sk-run-SECRET-55555"


def _first_candidate(body):
    text = body["messages"][-1]["content"]
    text = text if isinstance(text, str) else text[0]["text"]
    ids = re.findall(r"^(\d+): (?:frontier|local-front)", text, flags=re.M)
    reply = {"candidate": int(ids[0]) if ids else None, "rationale": "first listed", "subinstruction_done": False,
             "stop": not ids}
    return 200, completion(json.dumps(reply), 500, 30)


def _cfg(tiny_bench, out, srv, cache, mode):
    mdir, root, _ = tiny_bench
    client = {"base_url": srv.base_url, "model": "m", "api_key_env": "EVALTOOL_TEST_KEY", "cache_mode": mode,
              "cache_dir": str(cache), "prices": {"m": {"input": 1.0, "output": 4.0}}}
    return RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                     out=str(out), bootstrap=0, limit=1, max_steps=40, policy="sparsenav",
                     policy_config={"decision_maker": "vlm", "frame_memory": 2,
                                    "decision_maker_config": {"client": client, "max_frames": 2}},
                     record=RecordConfig(enabled=True, observation_every=10, bev_every=3))


@pytest.mark.slow
def test_record_run_then_replay_only_run(tiny_bench, tmp_path, monkeypatch):
    monkeypatch.setenv("EVALTOOL_TEST_KEY", KEY)
    cache = tmp_path / "cache"
    with ScriptedServer(default=_first_candidate) as srv:
        first = run_benchmark(_cfg(tiny_bench, tmp_path / "rec", srv, cache, "record"))
        n = len(srv.requests)
        assert n >= 2 and all(h["Authorization"] == f"Bearer {KEY}" for h in srv.headers)
        assert sum(p["type"] == "image_url" for p in srv.requests[-1]["messages"][1]["content"]) == 3  # BEV + 2 RGB
        second = run_benchmark(_cfg(tiny_bench, tmp_path / "rep", srv, cache, "replay-only"))
        assert len(srv.requests) == n  # zero requests
    p1 = json.loads((first.out_dir / "predictions.json").read_text())
    p2 = json.loads((second.out_dir / "predictions.json").read_text())
    assert p1 == p2
    m1 = json.loads((first.out_dir / "manifest.json").read_text())
    m2 = json.loads((second.out_dir / "manifest.json").read_text())
    assert m1["vlm_usage"]["vlm_requests"] == n and m1["vlm_usage"]["vlm_prompt_tokens"] == 500 * n
    assert m1["vlm_usage"]["vlm_cost_usd"] == pytest.approx(n * (500 * 1.0 + 30 * 4.0) / 1e6)
    assert m2["vlm_usage"]["vlm_requests"] == 0 and m2["vlm_usage"]["vlm_cached"] == n
    from evaltool.logs.reader import EpisodeLogReader

    log = next((first.out_dir / "episodes").glob("*.mcap"))
    with EpisodeLogReader(log) as reader:
        keys = [d["cache_key"] for d in reader.decisions()]
    assert keys and all(k and len(k) == 64 for k in keys)
    for f in [*tmp_path.rglob("*")]:
        if f.is_file():
            assert KEY.encode() not in f.read_bytes(), f
