"""run_benchmark: the run folder round trip, determinism, --record logs, interrupted and failed runs."""

from __future__ import annotations

import json

import pytest

from evaltool.agent.policy import POLICIES
from evaltool.agent.reference import ReferencePolicy
from evaltool.cli.main import main
from evaltool.errors import SimulationError
from evaltool.runs.config import RecordConfig, RunConfig
from evaltool.runs.runner import run_benchmark
from evaltool.runs.speed import SpeedConfig

METRICS = ("sr", "spl", "ne", "osr", "ndtw", "cls", "pl", "steps")


def _config(tiny_bench, out, **kw) -> RunConfig:
    mdir, root, _ = tiny_bench
    return RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                     out=str(out), bootstrap=50, **kw)


def _score_json(capsys, argv) -> dict:
    capsys.readouterr()
    assert main(["score", *argv, "--format", "json", "--bootstrap", "50"]) == 0
    return json.loads(capsys.readouterr().out)


def _same_metrics(a: dict, b: dict) -> None:
    for m in METRICS:
        assert a["metrics"][m] == pytest.approx(b["metrics"][m], abs=1e-9), m


@pytest.fixture(scope="module")
def oracle_run(tiny_bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "oracle"
    cfg = _config(tiny_bench, out, policy="sparsenav-oracle", candidates="frontier+front",
                  record=RecordConfig(enabled=True, observation_every=5, bev_every=2))
    return cfg, run_benchmark(cfg)


def test_run_folder_round_trip(oracle_run, tiny_bench, capsys):
    cfg, result = oracle_run
    _, root, build = tiny_bench
    out = result.out_dir
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["schema_version"] == 1 and manifest["status"] == "complete"
    assert manifest["policy"] == "sparsenav-oracle" and manifest["decision_maker"] == "oracle"
    assert manifest["candidate_set"] == "frontier+front" and manifest["semantic_scope"] == "none"
    assert manifest["preset"]["name"] == "r2r" and manifest["preset"]["turn_angle_deg"] == 15.0
    assert manifest["dataset"]["manifest_hash"] == build.report["manifest_hash"]
    assert manifest["counts"] == {"completed": 4, "failed": 0}
    assert manifest["config"]["candidates"] == "frontier+front" and manifest["seeds"]["run"] == 0
    assert manifest["start_time"] <= manifest["end_time"]
    assert any("oracle" in s for s in manifest["stand_ins"])
    assert "commit" in manifest["git"] and manifest["evaltool_version"]

    rows = [json.loads(line) for line in (out / "per_episode.jsonl").read_text().splitlines()]
    assert [r["episode_id"] for r in rows] == ["1", "2", "3", "4"] and all(r["status"] == "ok" for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and summary["distance"] == "logged"
    # closed-loop runs score with the scorer's VLN-CE defaults, and the summary names them
    assert summary["dtw"] == "fastdtw" and summary["d0"] == "info.geodesic_distance"
    assert summary["metrics"]["sr"] == pytest.approx(sum(r["sr"] for r in rows) / 4)

    preds = json.loads((out / "predictions.json").read_text())
    for r in rows:
        recs = preds[r["episode_id"]]
        assert len(recs) == r["steps"] + 1 and recs[-1]["stop"] and not any(x["stop"] for x in recs[:-1])
    scored = _score_json(capsys, ["--episodes", str(build.episodes_path), "--gt", str(build.gt_path),
                                  "--predictions", str(out / "predictions.json"), "--distance", f"geodesic:{root}"])
    _same_metrics(scored, summary)


def test_recorded_logs_score_like_the_summary(oracle_run, capsys):
    from evaltool.logs.reader import EpisodeLogReader

    _, result = oracle_run
    out = result.out_dir
    summary = json.loads((out / "summary.json").read_text())
    _same_metrics(_score_json(capsys, [str(out / "episodes")]), summary)
    _same_metrics(_score_json(capsys, [str(out)]), summary)  # the run folder itself works too
    with EpisodeLogReader(out / "episodes" / "1.mcap") as r:
        decisions = r.decisions()
        steps = r.trajectory().num_actions
        frames = sum(1 for _ in r.observations(decode_rgb=False))
    assert decisions and decisions[-1]["stop"] and decisions[0]["decision_maker"] == "oracle"
    assert "geodesic" in decisions[0]["rationale"]
    assert frames == steps // 5 + 1  # every 5th step, start included, none after STOP


def test_same_config_same_predictions(tiny_bench, tmp_path):
    a = run_benchmark(_config(tiny_bench, tmp_path / "a", policy="sparsenav-oracle", limit=2))
    b = run_benchmark(_config(tiny_bench, tmp_path / "b", policy="sparsenav-oracle", limit=2))
    assert (a.out_dir / "predictions.json").read_bytes() == (b.out_dir / "predictions.json").read_bytes()


def test_interrupted_run_keeps_finished_episodes(tiny_bench, tmp_path):
    def stop_after_two(rep):
        if rep.index == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_benchmark(_config(tiny_bench, tmp_path / "r", policy="reference"), progress=stop_after_two)
    rows = (tmp_path / "r" / "per_episode.jsonl").read_text().splitlines()
    assert len(rows) == 2
    assert set(json.loads((tmp_path / "r" / "predictions.json").read_text())) == {"1", "2"}
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["end_time"]


class _FailingSecond(ReferencePolicy):
    name = "test-failing-second"

    def run_episode(self, env, hooks, truth=None):
        if env.episode.episode_id == "2":
            env.reset()
            raise SimulationError("the test's policy gives up", record=env.episode.episode_id)
        return super().run_episode(env, hooks, truth=truth)


def test_failed_episode_is_recorded_and_counted(tiny_bench, tmp_path):
    if "test-failing-second" not in POLICIES:
        POLICIES.add("test-failing-second", _FailingSecond)
    result = run_benchmark(_config(tiny_bench, tmp_path / "f", policy="test-failing-second", limit=3))
    assert (result.completed, result.failed) == (2, 1)
    rows = [json.loads(x) for x in (tmp_path / "f" / "per_episode.jsonl").read_text().splitlines()]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "gives up" in rows[1]["error"] and rows[1]["sr"] == 0.0  # scored where it stood (no STOP)
    assert result.summary.episodes == 3 and result.summary.metrics["sr"] == pytest.approx(2 / 3)
    assert any("1 episodes failed" in n for n in result.summary.notes)


def test_existing_run_folder_is_refused(tiny_bench, tmp_path):
    from evaltool.errors import ConfigError

    run_benchmark(_config(tiny_bench, tmp_path / "x", policy="reference", limit=1))
    with pytest.raises(ConfigError, match="already holds a run"):
        run_benchmark(_config(tiny_bench, tmp_path / "x", policy="reference", limit=1))


def test_log_replay_reproduces_a_recorded_run(oracle_run, tiny_bench, tmp_path):
    cfg, result = oracle_run
    replay = run_benchmark(_config(
        tiny_bench, tmp_path / "replay", policy="sparsenav", candidates="frontier+front",
        policy_config={"decision_maker": "log-replay", "decision_maker_config": {"log_dir": str(result.out_dir / "episodes")}},
    ))
    assert replay.failed == 0
    original = json.loads((result.out_dir / "predictions.json").read_text())
    replayed = json.loads((replay.out_dir / "predictions.json").read_text())
    assert replayed == original  # same actions, same poses, same stops, without the oracle
    manifest = json.loads((replay.out_dir / "manifest.json").read_text())
    assert manifest["decision_maker"] == "log-replay"
    assert any("log replay" in s for s in manifest["stand_ins"])


def test_log_replay_without_a_log_fails_the_episode_with_the_reason(tiny_bench, tmp_path):
    from evaltool.errors import ConfigError

    with pytest.raises(ConfigError, match="no episode produced a trajectory"):
        run_benchmark(_config(
            tiny_bench, tmp_path / "replay", policy="sparsenav", limit=1,
            policy_config={"decision_maker": "log-replay", "decision_maker_config": {"log_dir": str(tmp_path / "none")}},
        ))
    row = json.loads((tmp_path / "replay" / "per_episode.jsonl").read_text().splitlines()[0])
    assert row["status"] == "failed" and "no episode log to replay" in row["error"]


def test_score_run_dir_reads_only_the_listed_logs_of_finished_episodes(oracle_run, tmp_path, capsys):
    import shutil

    _, result = oracle_run
    run = tmp_path / "run"
    shutil.copytree(result.out_dir, run)
    shutil.copy(run / "episodes" / "1.mcap", run / "episodes" / "old-run-1.mcap")  # a log of an earlier run
    rows = (run / "per_episode.jsonl").read_text().splitlines()
    (run / "per_episode.jsonl").write_text("\n".join(rows[:3]) + "\n")  # episode 4 never finished
    capsys.readouterr()
    assert main(["score", str(run), "--format", "json", "--bootstrap", "50"]) == 0
    scored = json.loads(capsys.readouterr().out)
    assert scored["episodes"] == 3
    assert any("unfinished episodes not scored: 4" in n for n in scored["notes"])
    assert any("not listed in the run's manifest ignored" in n for n in scored["notes"])


SEMANTIC = {"decision_maker": "language-rules", "instruction_manager": "rules", "semantic_scope": "instruction",
            "schedule": "on-demand", "trigger": "subinstruction", "segmenter": "oracle", "map": {"depth_stride": 2}}


def test_sparse_frames_give_the_same_run_as_whole_frames(tiny_bench, tmp_path, monkeypatch):
    """Sparse frames between decisions, and at decisions frames cast only where the asked objects can
    show (then completed where the segmenter needs more): the same run as whole frames throughout."""
    from evaltool.agent.policy import make_policy
    from evaltool.sim.camera import SimCamera
    from evaltool.sim.presets import get_preset

    partial = []
    observation_of = SimCamera.observation_of

    def counted(self, object_ids, pad=0):
        obs = observation_of(self, object_ids, pad)
        partial.append(bool(obs.extras.get("partial")))
        return obs

    monkeypatch.setattr(SimCamera, "observation_of", counted)
    assert make_policy("sparsenav", SEMANTIC).frame_stride(get_preset("r2r")) == 2
    a = run_benchmark(_config(tiny_bench, tmp_path / "sparse", policy="sparsenav", policy_config=SEMANTIC, limit=2))
    assert sum(partial) >= 3  # frames of the asked objects only were read
    b = run_benchmark(_config(tiny_bench, tmp_path / "whole", policy="sparsenav", policy_config=SEMANTIC, limit=2,
                              speed=SpeedConfig(sparse_frames=False)))
    assert (a.out_dir / "predictions.json").read_bytes() == (b.out_dir / "predictions.json").read_bytes()

    def timeless(x):  # wall times aside
        if isinstance(x, dict):
            return {k: timeless(v) for k, v in x.items() if not k.endswith("seconds")}
        return [timeless(v) for v in x] if isinstance(x, list) else x

    def rows(run):
        return [timeless(json.loads(x)) for x in (run.out_dir / "per_episode.jsonl").read_text().splitlines()]

    ra, rb = rows(a), rows(b)
    assert ra == rb and sum(r["perception"]["segmentation_calls"] for r in ra) > 0  # grounding saw whole frames
    ma, mb = (json.loads((r.out_dir / "manifest.json").read_text()) for r in (a, b))
    assert ma["config_hash"] == mb["config_hash"]  # sparse_frames changes no result: not part of the identity
    assert ma["config"]["speed"]["sparse_frames"] is True and mb["config"]["speed"]["sparse_frames"] is False
