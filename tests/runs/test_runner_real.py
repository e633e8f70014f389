"""``evaltool run --benchmark r2r-ce --scenes-dir DIR``: R2R-CE-format episodes closed-loop on an MP3D-format scan."""

from __future__ import annotations

import json

import pytest

from evaltool.cli.main import main
from evaltool.runs.config import RunConfig
from evaltool.runs.runner import run_benchmark
from tests.scenes.scans import r2r_ce_episode, write_mp3d_scan, write_r2r_ce_split

SCAN = "synthScan01"


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("real")
    scenes = tmp / "scene_datasets"
    d = write_mp3d_scan(scenes / "mp3d", SCAN)
    (d / f"{SCAN}.navmesh").write_bytes(b"recast navmesh stand-in")
    eps = [r2r_ce_episode(1, SCAN), r2r_ce_episode(2, "missingScan"), r2r_ce_episode(3, SCAN, start=(1.0, 0.0, -2.0),
                                                                                    goal=(4.8, 0.0, -0.9))]
    write_r2r_ce_split(tmp / "r2r_ce", eps)
    return tmp, scenes, tmp / "r2r_ce"


@pytest.mark.parametrize("policy", ["reference", "sparsenav-oracle"])
def test_r2r_ce_episodes_run_closed_loop_and_score(layout, policy):
    tmp, scenes, eps = layout
    cfg = RunConfig(benchmark="r2r-ce", split="val_unseen", policy=policy, scenes_dir=str(scenes),
                    episodes_dir=str(eps), out=str(tmp / policy), bootstrap=0)
    result = run_benchmark(cfg)
    assert (result.completed, result.failed) == (2, 0)
    m = result.summary.metrics
    assert m["sr"] == 1.0 and m["ne"] < 1.0 and m["pl"] > 4.0  # the goals are 3.8-4.7 m from the starts
    if policy == "reference":
        assert m["spl"] > 0.95
    manifest = json.loads((result.out_dir / "manifest.json").read_text())
    real = manifest["real_scenes"]
    assert real["skipped"] == {"count": 1, "by_scan": {"missingScan": ["2"]}}
    assert real["coverage"]["overall"] == {"episodes": 2, "starts_on_map": 1.0, "goals_on_map": 1.0, "goals_reachable": 1.0}
    assert "not read" in real["navmesh"][f"mp3d/{SCAN}/{SCAN}.glb"] and "navmesh" in real["distance"]
    assert "landmark" in real["relevance"]
    assert manifest["dataset"]["episodes_in_split"] == 3 and manifest["dataset"]["episodes_selected"] == 2
    assert manifest["preset"]["name"] == "r2r"
    rows = [json.loads(line) for line in (result.out_dir / "per_episode.jsonl").read_text().splitlines()]
    assert [r["episode_id"] for r in rows] == ["1", "3"]
    assert any("1 episodes skipped" in n and "missingScan" in n for n in result.summary.notes)
    assert any("starts 100.0%" in n for n in result.summary.notes)


def test_cli_runs_r2r_ce_on_a_scenes_dir(layout, capsys):
    tmp, scenes, eps = layout
    out = tmp / "cli"
    assert main(["run", "--benchmark", "r2r-ce", "--split", "val_unseen", "--scenes-dir", str(scenes),
                 "--episodes-dir", str(eps), "--policy", "reference", "--out", str(out), "--quiet"]) == 0
    assert "2 completed, 0 failed" in capsys.readouterr().out


def test_corrupt_annotation_fails_its_episodes_with_one_line(layout, tmp_path):
    _, scenes, eps = layout
    bad = tmp_path / "scenes"
    d = write_mp3d_scan(bad / "mp3d", SCAN)
    (d / f"{SCAN}.house").write_text("ASCII 1.1\nO 0 0 0 1 2\n")
    cfg = RunConfig(benchmark="r2r-ce", policy="reference", scenes_dir=str(bad), episodes_dir=str(eps),
                    out=str(tmp_path / "run"), bootstrap=0)
    from evaltool.errors import ConfigError

    with pytest.raises(ConfigError, match="no episode produced a trajectory"):
        run_benchmark(cfg)
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    errors = [f["error"] for f in manifest["failed"]]
    assert len(errors) == 2 and all(f"{SCAN}.house" in e and "O record has 6 fields" in e and "\n" not in e
                                    for e in errors)
    assert "O record" in manifest["real_scenes"]["coverage"]["errors"][SCAN]


def test_cli_bad_input_is_one_line(layout, tmp_path, capsys):
    _, scenes, eps = layout
    base = ["run", "--split", "val_unseen", "--out", str(tmp_path / "o"), "--quiet"]
    assert main([*base, "--benchmark", "r2r-ce", "--episodes-dir", str(eps)]) == 2
    err = capsys.readouterr().err.strip()
    assert "give --scenes-dir" in err and "\n" not in err
    assert main([*base, "--benchmark", "r2r-ce", "--scenes-dir", str(tmp_path / "none"), "--episodes-dir", str(eps)]) == 2
    assert "scenes dir is not a directory" in capsys.readouterr().err
    assert main([*base, "--benchmark", "gen-r2r", "--scenes-dir", str(scenes)]) == 2
    assert "scenes_dir / episodes_dir are for the real benchmarks" in capsys.readouterr().err
    (tmp_path / "no-episodes").mkdir()
    assert main([*base, "--benchmark", "r2r-ce", "--scenes-dir", str(scenes), "--episodes-dir", str(tmp_path / "no-episodes")]) == 2
    assert "episode file not found" in capsys.readouterr().err
    assert main([*base, "--benchmark", "r2r-ce", "--scenes-dir", str(scenes), "--episodes-dir", str(tmp_path)]) == 2
    assert "--out is also an input" in capsys.readouterr().err  # the run folder would lie inside the episodes folder


def test_config_fields_are_validated(tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.runs.config import load_run_config

    p = tmp_path / "run.yaml"
    p.write_text("benchmark: r2r-ce\nscenes_dir: [a, b]\n")
    with pytest.raises(ConfigError, match="scenes_dir") as info:
        load_run_config(p)
    assert str(p) in info.value.format()
    p.write_text("benchmark: gen-r2r\nepisodes_dir: /data/r2r\n")
    with pytest.raises(ConfigError, match="are for the real benchmarks"):
        load_run_config(p)
    assert load_run_config(None, {"benchmark": "r2r-ce", "scenes_dir": "/x"}).scenes_dir == "/x"
