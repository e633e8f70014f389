"""Replay speed, side by side in one process, on the logs of a recorded closed-loop run.

A 4-episode generated benchmark is run closed loop (``sparsenav``, oracle decisions, ``frontier+front``,
instruction-scope grounding with the sub-instruction trigger and the oracle segmenter; every frame
recorded: 256x256 depth 16UC1, RGB, visibility truth and instance images); then, interleaved over
``REPEATS`` rounds, on the same logs:

- bare read: ``EpisodeLogReader.observations(decode_rgb=False)`` over every log (decode depth + pose);
- replay, geometry only: M_G from every logged frame, the candidate set at each logged decision
  (``decisions: false``);
- replay, oracle decisions: the same plus the privileged oracle at each decision and its stop test at
  each step (the scene's navigable map gives its goal distance);
- replay with the oracle segmenter: geometry + the recorded strategy's perception (on-demand), and the
  oracle segmenter on every decision (``continuous``), decisions off;
- closed loop without recording (the same policy and episodes in the simulator), and with recording.

Frames/s is logged frames / wall seconds; the goal is geometry-only replay >= 10x the closed loop that
recorded the logs.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

REPEATS = 2
PERCEPTION = {"decision_maker": "oracle", "candidate_set": "frontier+front", "semantic_scope": "instruction",
              "schedule": "on-demand", "trigger": "subinstruction", "segmenter": "oracle"}


def main() -> int:
    from evaltool.logs.reader import EpisodeLogReader
    from evaltool.replay import ReplayOptions, replay_logs, strategy_from_mapping
    from evaltool.runs.config import RecordConfig, RunConfig
    from evaltool.runs.runner import run_benchmark
    from tests.runs.bench import build_tiny

    tmp = Path(tempfile.mkdtemp(prefix="bench-replay-"))
    mdir, root, _ = build_tiny(tmp / "bench")

    def closed(out: str, record: bool) -> float:
        cfg = RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                        out=str(tmp / out), overwrite=True, bootstrap=0, policy="sparsenav", policy_config=dict(PERCEPTION),
                        record=RecordConfig(enabled=record, observation_every=1, bev_every=0))
        t0 = time.perf_counter()
        run_benchmark(cfg)
        return time.perf_counter() - t0

    closed("warm", False)  # scene load, imports
    closed("run", True)
    run = tmp / "run"
    logs = sorted((run / "episodes").glob("*.mcap"))
    frames = 0
    for f in logs:
        with EpisodeLogReader(f) as r:
            frames += sum(1 for _ in r.observations(decode_rgb=False))

    def bare() -> float:
        t0 = time.perf_counter()
        for f in logs:
            with EpisodeLogReader(f) as r:
                for _ in r.observations(decode_rgb=False):
                    pass
        return time.perf_counter() - t0

    geo = strategy_from_mapping({"decisions": False, "policy_config": {"candidate_set": "frontier+front"}}, label="geo")
    orc = strategy_from_mapping({"policy_config": {"decision_maker": "oracle", "candidate_set": "frontier+front"}}, label="oracle")
    seg = strategy_from_mapping({"decisions": False, "policy_config": PERCEPTION}, label="seg")
    seg_all = strategy_from_mapping({"decisions": False, "policy_config": {**PERCEPTION, "schedule": "continuous"}},
                                    label="seg-continuous")
    agree = {}

    def replay(strategy) -> float:
        t0 = time.perf_counter()
        res = replay_logs([run], [strategy], ReplayOptions())
        agree[strategy.label] = res.aggregates[strategy.label]
        return time.perf_counter() - t0

    replay(orc)  # warm: the scene's navigable map for the oracle is built per call (not cached across calls)
    times: dict[str, list[float]] = {"bare read": [], "replay geometry": [], "replay oracle": [],
                                     "replay oracle seg.": [], "replay seg. every dec.": [], "closed loop": [],
                                     "closed loop + record": []}
    for _ in range(REPEATS):
        times["bare read"].append(bare())
        times["replay geometry"].append(replay(geo))
        times["replay oracle"].append(replay(orc))
        times["replay oracle seg."].append(replay(seg))
        times["replay seg. every dec."].append(replay(seg_all))
        times["closed loop"].append(closed("plain", False))
        times["closed loop + record"].append(closed("run2", True))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{len(logs)} episodes, {frames} logged frames (256x256 depth), {REPEATS} interleaved rounds, median wall s")
    print(f"{'what':<24}{'s':>8}{'frames/s':>10}{'x closed loop+record':>22}")
    for k, s in med.items():
        print(f"{k:<24}{s:8.2f}{frames / s:10.1f}{med['closed loop + record'] / s:22.2f}")
    a = agree["oracle"]
    print(f"oracle replay agreement by candidate {a['agree_by_candidate']}, decisions {a['decisions']}")
    for k in ("seg", "seg-continuous"):
        print(f"{k}: segmentation calls {agree[k]['segmentation_calls']}, {agree[k]['segmentation_seconds']:.3f} s")
    ratio = med["closed loop + record"] / med["replay geometry"]
    print(f"geometry-only replay vs the recording closed loop: {ratio:.2f}x (goal >= 10x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
