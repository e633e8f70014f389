"""A recorded closed-loop run for the truth and replay tests (tiny generated benchmark, oracle decisions,
instruction-scope grounding with the sub-instruction trigger and the oracle segmenter, every frame
logged as exact 32FC1 depth so a replay can rebuild the same map)."""

from __future__ import annotations

from pathlib import Path

from tests.runs.bench import build_tiny

#: the policy_config the fixture run was recorded with
RECORDED = {"decision_maker": "oracle", "candidate_set": "frontier+front", "semantic_scope": "instruction",
            "schedule": "on-demand", "trigger": "subinstruction", "segmenter": "oracle"}


def record_run(root: Path, limit: int | None = None, **record):
    """(run folder, (manifest dir, datasets root, build)) of a recorded run with ``RECORDED``."""
    from evaltool.runs.config import RecordConfig, RunConfig
    from evaltool.runs.runner import run_benchmark

    mdir, broot, build = build_tiny(root / "bench")
    rec = {"enabled": True, "observation_every": 1, "bev_every": 0, "depth_encoding": "32FC1", "rgb": False, **record}
    cfg = RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(broot),
                    out=str(root / "run"), bootstrap=0, limit=limit, policy="sparsenav", policy_config=dict(RECORDED),
                    record=RecordConfig(**rec))
    result = run_benchmark(cfg)
    return result.out_dir, (mdir, broot, build)


def write_strategies(folder: Path) -> tuple[Path, Path]:
    """Two strategy files in ``folder``: ``geometry`` (no decisions) and ``local`` (oracle decisions)."""
    geo = folder / "geo.yaml"
    geo.write_text("label: geometry\ndecisions: false\npolicy_config: {candidate_set: frontier+front, semantic_scope: none}\n")
    local = folder / "local.yaml"
    local.write_text("policy_config: {decision_maker: oracle, candidate_set: local, semantic_scope: none}\n")
    return geo, local
