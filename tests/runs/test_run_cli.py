"""``evaltool run``: flags over a YAML file, the score table at the end, one-line errors."""

from __future__ import annotations

import json

from evaltool.cli.main import main


def test_run_command(tiny_bench, tmp_path, capsys):
    mdir, root, _ = tiny_bench
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"benchmark: test-tiny\nmanifest_dir: {mdir}\ndatasets_root: {root}\nlimit: 3\nbootstrap: 20\n")
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--policy", "reference", "--episodes", "2,3", "--limit", "1",
                 "--out", str(out), "--record"]) == 0
    captured = capsys.readouterr()
    assert "SR ↑" in captured.out and "1 episodes" in captured.out
    assert "[1/1] episode 2: stop" in captured.err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["limit"] == 1 and manifest["config"]["record"]["enabled"]
    assert sorted(p.name for p in (out / "episodes").iterdir()) == ["2.mcap"]


def test_run_command_errors_are_one_line(tiny_bench, tmp_path, capsys):
    mdir, root, _ = tiny_bench
    argv = ["run", "--benchmark", "test-tiny", "--out", str(tmp_path / "r"), "--config", str(tmp_path / "c.yaml")]
    (tmp_path / "c.yaml").write_text(f"manifest_dir: {mdir}\ndatasets_root: {root}\n")
    assert main([*argv, "--policy", "sparsenav-orcle"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean 'sparsenav-oracle'" in err
    assert main([*argv, "--policy", "reference", "--episodes", "999"]) == 2
    assert "unknown episode ids 999" in capsys.readouterr().err


def test_run_sparsenav_runs_the_sparsenav_default_and_prints_its_stand_ins(tiny_bench, tmp_path, capsys):
    """``--policy sparsenav`` is the paper's loop as the ablation tables' default runs it (non-privileged
    decisions, instruction-scope grounding on the on-demand sub-instruction trigger), not the oracle; the
    run's stand-ins end stdout."""
    mdir, root, _ = tiny_bench
    out = tmp_path / "run"
    assert main(["run", "--benchmark", "test-tiny", "--policy", "sparsenav", "--limit", "1", "--manifests", str(mdir),
                 "--datasets-root", str(root), "--out", str(out), "--quiet"]) == 0
    stdout = capsys.readouterr().out
    manifest = json.loads((out / "manifest.json").read_text())
    cfg = manifest["policy_config"]
    assert (cfg["decision_maker"], cfg["semantic_scope"], cfg["schedule"], cfg["trigger"]) == (
        "language-rules", "instruction", "on-demand", "subinstruction")
    tail = stdout[stdout.index("stand-ins:"):].splitlines()
    assert tail[0] == "stand-ins:" and [f"  - {s}" for s in manifest["stand_ins"]] == tail[1:]
    assert any("language-rules" in s for s in tail) and not any("oracle (geodesic" in s for s in tail)
