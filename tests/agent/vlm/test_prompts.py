"""Every prompt as it reaches the model, from a real run: no doubled braces, no unfilled {fields}, no
placeholder text; the cache reads as what the model was asked; a prompt's version is in the key."""

from __future__ import annotations

import json
import re

import pytest

from evaltool.agent.vlm.prompts import load_prompt, template_fields
from evaltool.errors import ConfigError
from evaltool.runs.config import RunConfig
from evaltool.runs.runner import run_benchmark
from tests.agent.vlm.server import ScriptedServer, completion

PROMPTS = ("decision", "trigger", "instructions")
UNFILLED = re.compile(r"\{[A-Za-z_][A-Za-z0-9_]*\}")
PLACEHOLDER = re.compile(r"<[^<>\n]{1,80}>|\bTODO\b|\bTBD\b|\bXXX\b|lorem|\bNone\b|\bnan\b|object at 0x|array\(|Namespace\(")


def problems(text: str) -> list[str]:
    """What is wrong with a text as sent to the model."""
    out = []
    if "{{" in text or "}}" in text:
        out.append("doubled braces")
    out += [f"unfilled {m}" for m in UNFILLED.findall(text)]
    out += [f"placeholder {m!r}" for m in PLACEHOLDER.findall(text)]
    return out


def test_the_checker_catches_what_the_old_prompts_sent():
    assert problems('Reply: {{"candidate": <candidate id as an integer>}}') == [
        "doubled braces", "placeholder '<candidate id as an integer>'"]
    assert problems("Decision {index}, None actions") == ["unfilled {index}", "placeholder 'None'"]
    assert problems('{"candidate": 3, "stop": false}') == []


def _text(message) -> str:
    c = message["content"]
    return c if isinstance(c, str) else "\n".join(p["text"] for p in c if p["type"] == "text")


def _answer():
    seen = {"decision": 0, "trigger": 0, "instructions": 0}

    def answer(body):
        msgs = body["messages"]
        system, last = msgs[0]["content"], _text(msgs[-1])
        kind = ("instructions" if system.startswith("You split") else
                "trigger" if system.startswith("You judge") else "decision")
        seen[kind] += 1
        if seen[kind] == 1:  # the first reply of each kind cannot be used: a repair request follows
            return 200, completion("Let me look at the picture first.")
        if kind == "instructions":
            text = last.split("Instruction: ", 1)[-1].strip() if len(msgs) == 2 else "Walk ahead and stop."
            return 200, completion(json.dumps({"steps": [{"text": text, "landmarks": ["bed"]}]}))
        if kind == "trigger":
            return 200, completion('{"labels": [], "visible": false, "ground": false}')
        ids = re.findall(r"^(\d+): ", _text(msgs[1]), flags=re.M)
        reply = {"candidate": int(ids[0]) if ids else None, "rationale": "first listed", "subinstruction_done": False,
                 "stop": not ids}
        return 200, completion(json.dumps(reply))

    return answer


@pytest.mark.slow
def test_every_template_as_sent_in_a_real_run_and_the_cache_reads_as_asked(tiny_bench, tmp_path):
    mdir, root, _ = tiny_bench
    cache = tmp_path / "cache"
    with ScriptedServer(default=_answer()) as srv:
        client = {"base_url": srv.base_url, "model": "m", "api_key_env": "", "cache_mode": "record",
                  "cache_dir": str(cache), "max_retries": 0}
        cfg = RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                        out=str(tmp_path / "run"), bootstrap=0, limit=1, max_steps=60, policy="sparsenav",
                        policy_config={"decision_maker": "vlm", "frame_memory": 2, "semantic_scope": "instruction",
                                       "schedule": "on-demand", "trigger": "subinstruction",
                                       "instruction_manager": "llm", "instruction_manager_config": {"client": client},
                                       "visibility_judge": "vlm", "visibility_judge_config": client,
                                       "decision_maker_config": {"client": client, "max_frames": 2}})
        run_benchmark(cfg)
        requests = list(srv.requests)
    kinds = {"You split": 0, "You judge": 0, "You are the navigation": 0}
    repairs = 0
    for body in requests:
        msgs = body["messages"]
        kinds[next(k for k in kinds if msgs[0]["content"].startswith(k))] += 1
        for m in msgs:
            if m["role"] != "assistant":  # the model's own earlier reply is not ours to check
                assert problems(_text(m)) == [], (m["role"], _text(m))
        if len(msgs) > 2:
            repairs += 1
            assert _text(msgs[-1]).startswith("Your reply could not be used: no JSON object found")
    assert all(kinds.values()) and repairs == 3, (kinds, repairs)
    decision = next(b for b in requests if b["messages"][0]["content"].startswith("You are"))
    user = _text(decision["messages"][1])
    assert "Decision 1, after 0 actions. Images: the BEV, then the most recent camera frame." in user
    assert re.search(r"^\d+: frontier, \d+\.\d m (ahead|behind), \d+\.\d m (left|right)", user, flags=re.M)
    # the cache: one readable entry per request, with the prompt tag and the texts as sent
    entries = [json.loads(p.read_text()) for p in cache.rglob("*.json")]
    assert len(entries) == len({json.dumps(b, sort_keys=True) for b in requests})  # a request repeated is one entry
    tags = {e["prompt"] for e in entries}
    assert tags == {load_prompt(n).tag for n in PROMPTS} == {"decision@v2", "trigger@v2", "instructions@v2"}
    sent = {json.dumps([_text(m) for m in b["messages"]]) for b in requests}
    for e in entries:
        texts = ["\n".join(x for x in m["content"] if not x.startswith("<")) if isinstance(m["content"], list)
                 else m["content"] for m in e["messages"]]
        assert json.dumps(texts) in sent
        images = [x for m in e["messages"] if isinstance(m["content"], list) for x in m["content"] if x.startswith("<")]
        assert set(images) <= {"<image_url>"} and "base64" not in json.dumps(e)


def test_templates_hold_no_literal_braces_and_fields_are_plain():
    for name in PROMPTS:
        p = load_prompt(name)
        assert "{{" not in p.system and "}}" not in p.system and not UNFILLED.search(p.system)
        assert set(template_fields(p.repair)) <= {"problem", "ids"}
    assert template_fields(load_prompt("decision").user) == ("progress", "candidates", "landmarks", "decision", "step", "images")
    with pytest.raises(ValueError, match="literal braces"):
        template_fields('Reply {{"a": 1}} about {x}')
    with pytest.raises(ConfigError, match="needs the field"):
        load_prompt("trigger").render_user()


def test_a_new_prompt_version_misses_the_old_entries(tmp_path):
    from evaltool.agent.vlm.client import ChatClient
    from evaltool.agent.vlm.config import VLMClientConfig

    msgs = [{"role": "user", "content": "same text"}]
    with ScriptedServer(default=(200, completion("{}"))) as srv:
        cfg = VLMClientConfig(base_url=srv.base_url, model="m", api_key_env="", cache_mode="replay", cache_dir=str(tmp_path))
        c = ChatClient(cfg)
        c.complete(msgs, "decision@v2")
        c.complete(msgs, "decision@v2")
        c.complete(msgs, "decision@v3")
        assert len(srv.requests) == 2 and c.usage.cached == 1
    assert c.request_key(msgs, "decision@v2") != c.request_key(msgs, "decision@v1")
