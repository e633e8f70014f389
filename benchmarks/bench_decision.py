"""Decision makers' own cost, each beside the plain reference it should be small against.

1. ``language-rules``: one decision (rules over 10 memory entries and the real candidates of a
   generated apartment mid-episode) beside one rendered frame of the same simulator (``SimEnv.observe``:
   RGB + depth + instance ids from open3d ray casting) and beside candidate generation.
2. The VLM client's own overhead per request against a local chat-completions server that answers at
   once: ``ChatClient.complete`` minus a bare ``http.client`` POST of the same body in the same
   process (the difference is the client's JSON, key, retry and accounting work, not the server's);
   and building the request's images (PNG-encoding a 512 px BEV and two 224 px frames).
3. Replay-only throughput: requests answered per second from a recorded cache, beside calling the
   local server (cache off).
Medians of repeated runs; compare the ratios, not the absolute times (a loaded machine).
"""

from __future__ import annotations

import http.client
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaltool.agent.language_rules import LanguageRulesConfig, LanguageRulesMaker  # noqa: E402
from evaltool.agent.sparsenav import SparseNavConfig, SparseNavPolicy  # noqa: E402
from evaltool.agent.task import SubGoal  # noqa: E402
from evaltool.agent.vlm.client import ChatClient, user_message  # noqa: E402
from evaltool.agent.vlm.config import VLMClientConfig  # noqa: E402
from evaltool.data.actions import Action  # noqa: E402
from evaltool.geometry.candidates import CandidateIds, generate_candidates  # noqa: E402
from evaltool.geometry.obstacle_map import ObstacleMap  # noqa: E402
from evaltool.scenes.resolve import open_scene  # noqa: E402
from evaltool.sim.env import SimEnv  # noqa: E402
from tests.agent.vlm.server import ScriptedServer, completion  # noqa: E402
from tests.runs.bench import build_tiny, load_tiny  # noqa: E402


def median_ms(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def bench_rules(tmp: Path) -> None:
    _, root, build = build_tiny(tmp)
    ep = load_tiny(build)[0]
    env = SimEnv(open_scene(ep.scene_id, root), ep, "r2r", render_rgb=True)
    policy = SparseNavPolicy(SparseNavConfig())
    omap = ObstacleMap(policy.map_config(env.preset))
    omap.update(env.reset())
    for _ in range(24):
        omap.update(env.step(Action.LEFT))
    ids = CandidateIds(0.5)
    cands = generate_candidates(omap, env.plane_position, env.heading, ids=ids)
    rng = np.random.default_rng(0)
    labels = ["couch", "table", "lamp", "sink", "bed", "tv", "shelf", "rug", "desk", "plant"]
    entries = tuple(NS(label=lab, center=np.array([rng.uniform(-5, 5), 0.0, rng.uniform(-5, 5)])) for lab in labels)
    subs = (SubGoal("Walk to the lamp.", ("lamp",), "walk", "to"), SubGoal("Turn left at the bed.", ("bed",), "turn", "at", "left"),
            SubGoal("Stop next to the plant.", ("plant",), "stop", "next to"))
    ctx = NS(task=NS(sub_goals=subs), state=NS(progress=NS(active=1), landmarks=entries, frames=()), index=3, step=40,
             agent_plane=env.plane_position, heading=env.heading, candidates=cands, omap=omap, bev=None, truth=None)
    maker = LanguageRulesMaker(LanguageRulesConfig())
    maker.reset(ctx.task)
    t_rules = median_ms(lambda: maker.decide(ctx), 200)
    t_frame = median_ms(env.observe, 15)
    t_cands = median_ms(lambda: generate_candidates(omap, env.plane_position, env.heading), 15)
    print(f"language-rules decision: {t_rules:.3f} ms ({len(cands)} candidates, {len(entries)} memory entries)")
    print(f"one rendered frame (RGB+depth+ids): {t_frame:.1f} ms -> decision = {t_rules / t_frame:.4f} of a frame")
    print(f"candidate generation: {t_cands:.1f} ms -> decision = {t_rules / t_cands:.4f} of it")


def bench_client(tmp: Path) -> None:
    bev = np.random.default_rng(1).integers(0, 255, (512, 512, 3), dtype=np.uint8)
    frames = [np.random.default_rng(k).integers(0, 255, (224, 224, 3), dtype=np.uint8) for k in (2, 3)]
    t_images = median_ms(lambda: user_message("x", [bev, *frames]), 10)
    msgs = [{"role": "system", "content": "s" * 2000}, user_message("u" * 1500, [bev[:128, :128], *[f[:64, :64] for f in frames]])]
    reply = completion('{"candidate": 1, "rationale": "r", "subinstruction_done": false, "stop": false}')
    with ScriptedServer(default=(200, reply)) as srv:
        cfg = VLMClientConfig(base_url=srv.base_url, model="m", api_key_env="", cache_mode="off", cache_dir="")
        client = ChatClient(cfg)
        body = json.dumps({"model": "m", "messages": msgs, **cfg.params()}).encode()
        port = srv.httpd.server_address[1]

        def raw():
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            conn.request("POST", "/v1/chat/completions", body=body, headers={"Content-Type": "application/json"})
            conn.getresponse().read()
            conn.close()

        t_raw = median_ms(raw, 60)
        t_client = median_ms(lambda: client.complete(msgs), 60)
        print(f"request body {len(body) / 1e3:.0f} kB: bare POST {t_raw:.2f} ms, ChatClient.complete {t_client:.2f} ms "
              f"-> client overhead {t_client - t_raw:.2f} ms per request ({(t_client - t_raw) / t_raw:+.0%} of the bare POST)")
        print(f"building a request's images (512 px BEV + two 224 px frames, PNG + base64): {t_images:.1f} ms")

        cache = tmp / "cache"
        n = 200
        rec = ChatClient(VLMClientConfig(base_url=srv.base_url, model="m", api_key_env="", cache_mode="record", cache_dir=str(cache)))
        requests = [[msgs[0], {"role": "user", "content": f"decision {i}"}] for i in range(n)]
        t0 = time.perf_counter()
        for m in requests:
            rec.complete(m)
        live = n / (time.perf_counter() - t0)
    rep = ChatClient(VLMClientConfig(base_url="http://127.0.0.1:9/v1", model="m", api_key_env="", cache_mode="replay-only",
                                     cache_dir=str(cache)))
    t0 = time.perf_counter()
    for m in requests:
        rep.complete(m)
    replay = n / (time.perf_counter() - t0)
    print(f"replay-only: {replay:.0f} requests/s from the cache vs {live:.0f}/s recording against the local server "
          f"({replay / live:.1f}x); {rep.usage.requests} requests sent while replaying")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bench_rules(Path(tmp) / "bench")
        bench_client(Path(tmp))


if __name__ == "__main__":
    main()
