"""Signals: SIGTERM / SIGINT of ``run`` and ``replay`` (real subprocesses) leave the manifest (a
replay's ``replay.json``) ``interrupted``, nothing running, and a state that ``--resume`` continues to exactly the uninterrupted
result; ``run --record`` killed with kill -9 leaves a log ``replay --recover`` uses; and what a resume
must refuse (another config, both flags, nothing to resume, a replay.json evaltool did not write)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from evaltool.errors import EvaltoolError
from evaltool.logs.reader import EpisodeLogReader
from tests.adversarial.conftest import Unchanged, assert_error, run_cli
from tests.replay_fixtures import write_strategies
from tests.signal_helpers import (
    HOW,
    kill9,
    left_in_group,
    lines,
    manifest,
    rows,
    start,
    stop,
    strip_timing,
    wait_for,
)


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    from tests.runs.bench import build_tiny

    return build_tiny(tmp_path_factory.mktemp("signals-bench"))


def _run(bench, out, *extra, policy="sparsenav-oracle"):
    mdir, root, _ = bench
    return ["run", "--benchmark", "test-tiny", "--split", "val_unseen", "--manifests", mdir, "--datasets-root", root,
            "--policy", policy, "--out", out, "--quiet", *extra]


@pytest.fixture(scope="module")
def uninterrupted(bench, tmp_path_factory):
    from evaltool.cli.main import main

    out = tmp_path_factory.mktemp("signals-run") / "whole"
    assert main([str(a) for a in _run(bench, out)]) == 0
    return out


def _same_run(a: Path, b: Path) -> None:
    assert rows(a / "per_episode.jsonl") == rows(b / "per_episode.jsonl")
    for name in ("predictions.json", "trajectories.jsonl"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa["metrics"] == sb["metrics"] and sa["ci95"] == sb["ci95"]


def _interrupted_line(err: str, how: str) -> str:
    line = err.strip().splitlines()[-1]
    assert f"interrupted by {how}" in line and "--resume" in line and "Traceback" not in err, err
    return line


# --- run ----------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.bad_input("signals", "run")
@pytest.mark.parametrize("how", sorted(HOW))
def test_a_signalled_run_is_interrupted_and_resumes_exactly(how, bench, uninterrupted, tmp_path, capsys):
    out = tmp_path / "run"
    proc = start(*_run(bench, out))
    wait_for(proc, lambda: lines(out / "per_episode.jsonl") >= 1, "the first episode finished")
    code, err = stop(proc, how)
    assert code == 128 + HOW[how][0]
    assert str(out) in _interrupted_line(err, how)
    assert left_in_group(proc.pid) == []
    m = manifest(out)
    assert m["status"] == "interrupted" and m["interrupted_by"] == how and m["end_time"]
    kept = rows(out / "per_episode.jsonl")
    assert 1 <= len(kept) < 4 and m["counts"]["completed"] + m["counts"]["failed"] == len(kept)
    assert set(json.loads((out / "predictions.json").read_text())) == {r["episode_id"] for r in kept}
    assert not (out / "summary.json").exists()

    guard = Unchanged(out)  # the same command without --resume: refused, nothing touched
    code, _, err = run_cli(capsys, *_run(bench, out))
    assert_error(code, err, out, "unfinished run", "--resume")
    guard.check()

    code, _, err = run_cli(capsys, *_run(bench, out, "--resume"))
    assert code == 0, err
    assert manifest(out)["status"] == "complete" and manifest(out)["counts"] == manifest(uninterrupted)["counts"]
    assert manifest(out)["resumed"] == {"episodes": len(kept), "start_time": m["start_time"], "status": "interrupted",
                                        "interrupted_by": how}
    _same_run(out, uninterrupted)


@pytest.mark.slow
@pytest.mark.bad_input("signals", "replay")
def test_a_recording_killed_with_kill_9_leaves_a_log_replay_recover_uses(bench, tmp_path, capsys):
    out = tmp_path / "rec"

    def unfinished_log_has_steps() -> bool:
        # a log on disk with its agent steps: the first chunks written by size may hold only the first
        # frame's images (a kill then leaves a log with no step to replay: a clear error, not this test)
        done = {json.loads(x)["episode_id"] for x in (out / "per_episode.jsonl").read_text().splitlines()} \
            if (out / "per_episode.jsonl").is_file() else set()
        logs = (out / "episodes").glob("*.mcap") if (out / "episodes").is_dir() else []
        for p in logs:
            if p.stem in done or p.stat().st_size < 100_000:
                continue
            try:
                with EpisodeLogReader(p, recover=True) as reader:
                    if reader.messages("/agent/step"):
                        return True
            except (EvaltoolError, OSError, ValueError):
                continue  # caught mid-write: look again
        return False

    proc = start(*_run(bench, out, "--record"))
    wait_for(proc, unfinished_log_has_steps, "an unfinished episode's log reached 100 kB with its steps on disk")
    kill9(proc)
    done = {r["episode_id"] for r in rows(out / "per_episode.jsonl")}
    (log,) = [p for p in (out / "episodes").glob("*.mcap") if p.stem not in done]
    assert manifest(out)["status"] == "running"  # kill -9: nothing could mark it

    code, _, err = run_cli(capsys, "inspect", log)
    assert_error(code, err, log, "--recover")
    code, text, err = run_cli(capsys, "inspect", log, "--recover")
    assert code == 0 and "damaged" in text and "/agent/step" in text

    strategy = tmp_path / "oracle.yaml"
    strategy.write_text("policy_config: {decision_maker: oracle, candidate_set: frontier+front}\n")
    code, _, err = run_cli(capsys, "replay", log, "--strategy", strategy)
    assert code == 2 and str(log) in err and "--recover" in err
    code, text, err = run_cli(capsys, "replay", log, "--strategy", strategy, "--recover", "--format", "json")
    assert code == 0, err
    (row,) = json.loads(text)["rows"]
    assert row["status"] == "ok" and row["episode_id"] == log.stem and row["truncated"]
    assert row["frames"] >= 8 and row["decisions_replayed"] >= 1 and row["decisions_logged"] >= 1


def _interrupted_folder(bench, out) -> Path:
    """A run folder stopped (Ctrl-C) after its first of two episodes, as the runner leaves it."""
    from evaltool.runs.config import RunConfig
    from evaltool.runs.runner import run_benchmark

    mdir, root, _ = bench

    def ctrl_c(rep):
        raise KeyboardInterrupt

    cfg = RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                    out=str(out), policy="reference", limit=2)
    with pytest.raises(KeyboardInterrupt, match="SIGINT.*--resume"):
        run_benchmark(cfg, progress=ctrl_c)
    return out


@pytest.mark.bad_input("signals", "run")
def test_an_interrupted_run_resumes_to_the_uninterrupted_result(bench, tmp_path, capsys):
    out = _interrupted_folder(bench, tmp_path / "r")
    assert manifest(out)["status"] == "interrupted" and lines(out / "per_episode.jsonl") == 1
    assert run_cli(capsys, *_run(bench, out, "--limit", "2", "--resume", policy="reference"))[0] == 0
    assert run_cli(capsys, *_run(bench, tmp_path / "whole", "--limit", "2", policy="reference"))[0] == 0
    _same_run(out, tmp_path / "whole")


@pytest.mark.bad_input("signals", "run")
def test_a_run_killed_with_kill_9_resumes(bench, tmp_path, capsys):
    """kill -9 leaves status running and, perhaps, a torn last row: --resume drops it and goes on."""
    out = _interrupted_folder(bench, tmp_path / "r")
    m = manifest(out)
    m["status"] = "running"
    (out / "manifest.json").write_text(json.dumps(m))
    with open(out / "per_episode.jsonl", "a") as f:
        f.write('{"episode_id": "2", "sta')
    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_run(bench, out, "--limit", "2", policy="reference"))
    assert_error(code, err, out, "status running", "--resume")
    guard.check()
    assert run_cli(capsys, *_run(bench, out, "--limit", "2", "--resume", policy="reference"))[0] == 0
    assert [r["episode_id"] for r in rows(out / "per_episode.jsonl")] == ["1", "2"]


@pytest.mark.bad_input("signals", "run")
def test_resume_of_another_config_is_refused(bench, tmp_path, capsys):
    out = _interrupted_folder(bench, tmp_path / "r")
    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_run(bench, out, "--limit", "2", "--seed", "7", "--resume", policy="reference"))
    assert_error(code, err, out, "another config", "--overwrite")
    guard.check()


@pytest.mark.bad_input("signals", "run")
def test_resume_and_overwrite_together_are_refused(bench, tmp_path, capsys):
    out = _interrupted_folder(bench, tmp_path / "r")
    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_run(bench, out, "--resume", "--overwrite", policy="reference"))
    assert_error(code, err, out, "choose one")
    guard.check()


@pytest.mark.bad_input("signals", "run")
def test_resume_without_out_is_refused_before_any_work(bench, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a for a in _run(bench, "x", "--resume", policy="reference") if a not in ("--out", "x")]
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *argv)
    assert_error(code, err, "--resume", "--out DIR")
    guard.check()


@pytest.mark.bad_input("signals", "run")
@pytest.mark.parametrize("where", ["missing", "empty"])
def test_resume_with_nothing_to_resume_is_refused(where, bench, tmp_path, capsys):
    out = tmp_path / "none"
    if where == "empty":
        out.mkdir()
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_run(bench, out, "--resume", policy="reference"))
    assert_error(code, err, out, "nothing to resume")
    guard.check()


# --- replay -------------------------------------------------------------------------------------

@pytest.fixture
def strategies(tmp_path):
    return write_strategies(tmp_path)


def _replay(run, strategies, out, *extra):
    return ["replay", run, *[a for s in strategies for a in ("--strategy", s)], "--out", out, "--format", "json", *extra]


@pytest.fixture(scope="module")
def whole_replay(recorded_run, tmp_path_factory):
    from evaltool.cli.main import main

    run, _ = recorded_run
    d = tmp_path_factory.mktemp("signals-replay")
    assert main([str(a) for a in _replay(run, write_strategies(d), d / "whole")]) == 0
    return d / "whole"


def _state(folder: Path) -> dict:
    return json.loads((folder / "replay.json").read_text())


def _same_replay(a: Path, b: Path) -> None:
    assert rows(a / "per_episode.jsonl") == rows(b / "per_episode.jsonl")
    da, db = _state(a), _state(b)
    skip = ("start_time", "end_time", "seconds", "resumed_rows")
    assert strip_timing({k: v for k, v in da.items() if k not in skip}) == strip_timing(
        {k: v for k, v in db.items() if k not in skip})


@pytest.mark.slow
@pytest.mark.bad_input("signals", "replay")
@pytest.mark.parametrize("how", sorted(HOW))
def test_a_signalled_replay_is_interrupted_and_resumes_exactly(how, recorded_run, whole_replay, tmp_path, capsys):
    run, _ = recorded_run
    geo, local = (whole_replay.parent / n for n in ("geo.yaml", "local.yaml"))
    out = tmp_path / "rp"
    proc = start(*_replay(run, (geo, local), out))
    wait_for(proc, lambda: lines(out / "per_episode.jsonl") >= 1, "the first row was written")
    code, err = stop(proc, how)
    assert code == 128 + HOW[how][0]
    _interrupted_line(err, how)
    assert left_in_group(proc.pid) == []
    m = _state(out)
    assert m["kind"] == "evaltool.replay" and m["status"] == "interrupted" and m["interrupted_by"] == how
    assert 1 <= lines(out / "per_episode.jsonl") == m["rows"] < 8 and "aggregates" not in m

    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_replay(run, (geo, local), out))
    assert_error(code, err, out, "unfinished replay", "--resume")
    guard.check()

    code, _, err = run_cli(capsys, *_replay(run, (geo, local), out, "--resume"))
    assert code == 0, err
    assert _state(out)["status"] == "complete" and _state(out)["resumed_rows"] >= 1
    _same_replay(out, whole_replay)


def _interrupted_replay(whole: Path, out: Path) -> Path:
    """A replay folder as an interrupt after three rows leaves it."""
    shutil.copytree(whole, out)
    done = _state(out)
    state = {k: done[k] for k in ("schema_version", "kind", "replay_hash", "start_time", "end_time")}
    (out / "replay.json").write_text(json.dumps({**state, "status": "interrupted", "interrupted_by": "SIGTERM", "rows": 3}))
    (out / "per_episode.jsonl").write_text("".join((out / "per_episode.jsonl").read_text().splitlines(True)[:3]))
    return out


@pytest.mark.bad_input("signals", "replay")
def test_an_interrupted_replay_resumes_to_the_uninterrupted_result(recorded_run, whole_replay, tmp_path, capsys):
    run, _ = recorded_run
    geo, local = (whole_replay.parent / n for n in ("geo.yaml", "local.yaml"))
    out = _interrupted_replay(whole_replay, tmp_path / "rp")
    code, _, err = run_cli(capsys, *_replay(run, (geo, local), out, "--resume"))
    assert code == 0, err
    assert _state(out)["resumed_rows"] == 3 and _state(out)["status"] == "complete"
    _same_replay(out, whole_replay)


@pytest.mark.bad_input("signals", "replay")
@pytest.mark.parametrize("extra, needles", [((), ("other strategies", "--overwrite")), (("--overwrite",), ("choose one",))])
def test_replay_resume_of_other_strategies_or_with_overwrite_is_refused(extra, needles, recorded_run, whole_replay,
                                                                       tmp_path, capsys):
    run, _ = recorded_run
    out = _interrupted_replay(whole_replay, tmp_path / "rp")
    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_replay(run, (whole_replay.parent / "geo.yaml",), out, "--resume", *extra))
    assert_error(code, err, out, *needles)
    guard.check()


@pytest.mark.bad_input("signals", "replay")
def test_replay_resume_with_nothing_to_resume_is_refused(recorded_run, strategies, tmp_path, capsys):
    run, _ = recorded_run
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *_replay(run, strategies[:1], tmp_path / "none", "--resume"))
    assert_error(code, err, tmp_path / "none", "nothing to resume")
    guard.check()


@pytest.mark.bad_input("signals", "replay")
def test_replay_never_writes_over_a_replay_json_it_did_not_write(recorded_run, strategies, tmp_path, capsys):
    run, _ = recorded_run
    out = tmp_path / "out"
    out.mkdir()
    (out / "replay.json").write_text(json.dumps({"my": "notes"}))
    guard = Unchanged(out)
    code, _, err = run_cli(capsys, *_replay(run, strategies[:1], out))
    assert_error(code, err, out, "holds replay.json, not written by evaltool", "--overwrite")
    guard.check()
