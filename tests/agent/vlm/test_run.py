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
        monkeypatch.delenv("EVALTOOL_TEST_KEY")  # replay-only sends nothing: it needs no key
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


def _llm_and_judge(body):
    system = body["messages"][0]["content"]
    if "split a navigation instruction" in system:
        reply = {"steps": [{"text": "Walk down the hallway", "landmarks": []},
                           {"text": "stop next to the plant", "landmarks": ["plant"]}]}
    else:
        assert "judge what a robot's camera sees" in system and body["messages"][1]["content"][1]["type"] == "image_url"
        reply = {"labels": ["plant"], "visible": True, "ground": True}
    return 200, completion(json.dumps(reply))


@pytest.mark.slow
def test_llm_manager_and_vlm_visibility_judge_in_the_loop(tmp_path):
    from evaltool.agent.policy import EpisodeHooks, make_policy
    from evaltool.sim.env import SimEnv
    from tests.agent.corridors import corridor, episode

    sc = corridor()
    ep = episode(sc.scene_id, "Walk down the hallway and stop next to the plant.", (0.0, 0.0, -9.3))
    with ScriptedServer(default=_llm_and_judge) as srv:
        client = {"base_url": srv.base_url, "model": "m", "api_key_env": "", "cache_mode": "off", "cache_dir": ""}
        # the rules without the frame-recognition stand-in: this test is of the LLM manager and the VLM
        # judge; with it the rules turn toward a far sighting of the plant, explore back and give up
        # 10.3 m away in this corridor (the memory never grounds it), a behaviour of the stand-in's rules
        policy = make_policy("sparsenav", {"decision_maker": "language-rules", "semantic_scope": "instruction",
                                           "decision_maker_config": {"recognition": {"enabled": False}},
                                           "instruction_manager": "llm", "instruction_manager_config": {"client": client},
                                           "visibility_judge": "vlm", "visibility_judge_config": client})
        assert policy.needs_rgb and not any("visibility: privileged" in s for s in policy.stand_ins)
        env = SimEnv(sc, ep, "r2r", max_steps=300, render_rgb=policy.needs_rgb)
        out = policy.run_episode(env, EpisodeHooks())
        systems = [r["messages"][0]["content"] for r in srv.requests]
    assert out.reason == "stop" and float(env.distance_to_goal(env.position)[0]) < 3.0
    assert sum("split a navigation" in s for s in systems) == 1 and sum("camera sees" in s for s in systems) >= 1


@pytest.mark.parametrize("raw,msg", [
    ({"visibility_judge": "human"}, "visibility_judge"), ({"visibility_judge": "vlm"}, "needs visibility_judge_config"),
    ({"instruction_manager": "annotated", "instruction_manager_config": {"x": 1}}, "takes no settings"),
    ({"instruction_manager": "llm", "instruction_manager_config": {"client": {"model": ""}}}, "model is empty"),
])
def test_bad_manager_and_judge_config(raw, msg):
    from evaltool.agent.policy import make_policy
    from evaltool.errors import ConfigError

    with pytest.raises(ConfigError, match=msg):
        make_policy("sparsenav", {"decision_maker": "language-rules", **raw})


@pytest.mark.slow
def test_a_dry_run_predicts_exactly_what_its_fallback_predicts_alone(tiny_bench, tmp_path, monkeypatch):
    """The fallback decides and checks for a stop on the way as it does alone: the same bytes."""
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)  # a dry run needs no key
    mdir, root, _ = tiny_bench
    loop = {"semantic_scope": "instruction", "schedule": "on-demand", "trigger": "subinstruction", "frame_memory": 2}

    def run(name, maker, maker_config):
        cfg = RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                        out=str(tmp_path / name), bootstrap=0, max_steps=200, policy="sparsenav",
                        policy_config={**loop, "decision_maker": maker, "decision_maker_config": maker_config})
        run_benchmark(cfg)
        rows = [json.loads(line) for line in (tmp_path / name / "per_episode.jsonl").read_text().splitlines()]
        return (tmp_path / name / "predictions.json").read_bytes(), rows

    alone, rows_alone = run("alone", "language-rules", {"patience": 0})
    dry, rows_dry = run("dry", "vlm", {"dry_run": True, "fallback_config": {"patience": 0},
                                       "client": {"model": "m", "prices": {"m": {"input": 1.0, "output": 2.0}}}})
    assert dry == alone
    assert [r["steps"] for r in rows_dry] == [r["steps"] for r in rows_alone]
    # every decision priced: the maker's (a stop on the way, by check_stop, is one decision more in the row)
    assert all(r["decisions"] - 1 <= r["stats"]["vlm_est_decisions"] == r["stats"]["vlm_est_requests"] <= r["decisions"]
               for r in rows_dry)
    assert all(r["stats"]["vlm_est_cost_usd"] > 0 for r in rows_dry)
