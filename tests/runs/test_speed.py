"""The speed settings: one typed config a run carries, environment variables as overrides read in one
place, never part of the config hash, and a run folder resumed across any change of them."""

from __future__ import annotations

import json

import pytest

from evaltool.configs import to_plain
from evaltool.errors import ConfigError
from evaltool.runs.config import NoiseConfig, RunConfig, load_run_config
from evaltool.runs.folder import canonical_hash, config_identity
from evaltool.runs.runner import run_benchmark
from evaltool.runs.speed import CACHE_ENV, MALLOC_ENV, THREADS_ENV, SpeedConfig, with_environment
from tests.adversarial.conftest import Unchanged, assert_error, run_cli

#: the config hash main computed for this config before the speed settings had a config of their own
#: (``sparse_frames`` a top-level field then): an existing run folder of it must resume
HASH_BEFORE = "bd43a675a475b981d610103bfd781b18d3d54ab06a894dff4b53db1d31ef144e"


def _hash(cfg: RunConfig) -> str:
    return canonical_hash(config_identity(to_plain(cfg), {"a": 1}, {"cache_key": "k", "manifest_hash": "m"}))


def test_the_defaults_are_those_runs_always_had():
    s = RunConfig().speed
    assert s == SpeedConfig(sparse_frames=True, frame_cache_mb=256.0, cast_threads=None, malloc_tuning=True)
    assert s.frame_cache_bytes == 256 << 20
    assert SpeedConfig(frame_cache_mb=0.5).frame_cache_bytes == 1 << 19


def test_casting_threads_every_core_alone_a_share_in_a_pool_unless_set(monkeypatch):
    import os

    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    auto = SpeedConfig()
    assert auto.threads_for(1) == 0  # open3d's default: every core
    assert auto.threads_for(2) == 4
    assert auto.threads_for(16) == 1  # more workers than cores: one thread each, never 0 (every core)
    assert SpeedConfig(cast_threads=3).threads_for(2) == 3  # the user's setting wins
    assert SpeedConfig(cast_threads=0).threads_for(4) == 0


def test_the_environment_overrides_the_config():
    base = SpeedConfig(frame_cache_mb=64.0, cast_threads=2, malloc_tuning=False)
    assert with_environment(base, {}) == base
    assert with_environment(base, {THREADS_ENV: " ", CACHE_ENV: ""}) == base  # empty: the config's value
    got = with_environment(base, {THREADS_ENV: "1", CACHE_ENV: "0.5", MALLOC_ENV: "1"})
    assert got == SpeedConfig(frame_cache_mb=0.5, cast_threads=1, malloc_tuning=True)
    assert with_environment(SpeedConfig(), {MALLOC_ENV: " 0 "}).malloc_tuning is False


@pytest.mark.parametrize("var, raw, expect", [
    (THREADS_ENV, "many", "$EVALTOOL_CAST_THREADS = 'many': expected a thread count >= 0"),
    (THREADS_ENV, "-1", "$EVALTOOL_CAST_THREADS = '-1'"),
    (THREADS_ENV, "1.5", "$EVALTOOL_CAST_THREADS = '1.5'"),
    (CACHE_ENV, "-1", "$EVALTOOL_FRAME_CACHE_MB = '-1': expected a size in MiB >= 0"),
    (CACHE_ENV, "nan", "$EVALTOOL_FRAME_CACHE_MB = 'nan'"),
    (CACHE_ENV, "inf", "$EVALTOOL_FRAME_CACHE_MB = 'inf'"),
    (MALLOC_ENV, "yes", "$EVALTOOL_MALLOC_TUNING = 'yes': expected 1"),
    (MALLOC_ENV, "2", "$EVALTOOL_MALLOC_TUNING = '2'"),
])
def test_a_bad_override_is_one_error_naming_the_variable(var, raw, expect):
    with pytest.raises(ConfigError, match=expect.replace("$", r"\$").replace(".", r"\.")):
        with_environment(SpeedConfig(), {var: raw})


@pytest.mark.parametrize("field, bad", [
    ("sparse_frames", "yes"), ("sparse_frames", 1), ("sparse_frames", None), ("malloc_tuning", 0),
    ("frame_cache_mb", -1), ("frame_cache_mb", True), ("frame_cache_mb", float("nan")), ("frame_cache_mb", "256"),
    ("cast_threads", -1), ("cast_threads", 1.5), ("cast_threads", True),
])
def test_a_bad_field_is_refused(field, bad):
    with pytest.raises(ConfigError, match=field):
        SpeedConfig(**{field: bad})


def test_no_speed_setting_changes_the_config_hash():
    cfg = RunConfig(benchmark="gen-r2r", split="val_unseen", policy="sparsenav-oracle", seed=3,
                    depth_noise=NoiseConfig(), max_steps=200)
    assert _hash(cfg) == HASH_BEFORE
    for speed in (SpeedConfig(sparse_frames=False), SpeedConfig(frame_cache_mb=0), SpeedConfig(cast_threads=1),
                  SpeedConfig(malloc_tuning=False)):
        assert _hash(RunConfig(**{**cfg.__dict__, "speed": speed})) == HASH_BEFORE


def _write_config(path, text: str):
    path.write_text(text)
    return path


@pytest.mark.bad_input("inputs", "run")
@pytest.mark.parametrize("block, needle", [
    ("speed: {frame_cache_mb: lots}", "speed.frame_cache_mb"),
    ("speed: {cast_threads: -2}", "cast_threads = -2"),
    ("speed: {cast_threads: 1.5}", "speed.cast_threads"),
    ("speed: {sparse_frames: maybe}", "speed.sparse_frames"),
    ("speed: {malloc_tuning: 3}", "speed.malloc_tuning"),
    ("speed: {frame_cache: 10}", "unknown key 'speed.frame_cache'"),
    ("speed: 4", "speed"),
    ("sparse_frames: false", "unknown key 'sparse_frames'"),
])
def test_a_bad_speed_setting_in_a_run_config_is_one_line(capsys, tmp_path, block, needle):
    cfg = _write_config(tmp_path / "run.yaml", f"benchmark: gen-r2r\n{block}\n")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--out", tmp_path / "out", "--quiet")
    assert_error(code, err, str(cfg), needle)
    guard.check()


def test_a_good_speed_block_loads(tmp_path):
    cfg = _write_config(tmp_path / "run.yaml", "speed: {sparse_frames: false, frame_cache_mb: 32, cast_threads: 1}\n")
    assert load_run_config(cfg).speed == SpeedConfig(sparse_frames=False, frame_cache_mb=32.0, cast_threads=1)


def _config(tiny_bench, out, **kw) -> RunConfig:
    mdir, root, _ = tiny_bench
    return RunConfig(benchmark="test-tiny", split="val_unseen", manifest_dir=str(mdir), datasets_root=str(root),
                     out=str(out), bootstrap=50, policy="sparsenav-oracle", **kw)


def test_a_run_folder_of_before_resumes_under_other_speed_settings(tiny_bench, tmp_path, monkeypatch):
    """A folder whose manifest is as main wrote it (``sparse_frames`` in its config, no ``speed``)
    resumes with other speed settings and an override, and ends as the uninterrupted run."""
    monkeypatch.delenv(CACHE_ENV, raising=False)
    whole = run_benchmark(_config(tiny_bench, tmp_path / "whole", limit=3))
    part = run_benchmark(_config(tiny_bench, tmp_path / "part", limit=2))
    manifest_path = part.out_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    old_config = {k: v for k, v in manifest["config"].items() if k != "speed"}
    manifest["config"] = {**old_config, "sparse_frames": True}
    manifest_path.write_text(json.dumps(manifest))
    monkeypatch.setenv(CACHE_ENV, "0")
    resumed = run_benchmark(_config(tiny_bench, tmp_path / "part", limit=3,
                                    speed=SpeedConfig(sparse_frames=False, cast_threads=1)), resume=True)
    after = json.loads(manifest_path.read_text())
    assert after["resumed"]["episodes"] == 2 and after["config_hash"] == manifest["config_hash"]
    assert after["config"]["speed"] == {"sparse_frames": False, "frame_cache_mb": 0.0, "cast_threads": 1,
                                        "malloc_tuning": True}
    assert resumed.completed == whole.completed == 3
    for name in ("predictions.json", "trajectories.jsonl"):
        assert (resumed.out_dir / name).read_bytes() == (whole.out_dir / name).read_bytes()


@pytest.mark.bad_input("inputs", "run")
@pytest.mark.parametrize("var, raw", [(THREADS_ENV, "two"), (CACHE_ENV, "-5"), (MALLOC_ENV, "yes")])
def test_a_bad_override_stops_a_run_before_any_work(capsys, tmp_path, monkeypatch, var, raw):
    monkeypatch.setenv(var, raw)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "run", "--benchmark", "gen-r2r", "--out", tmp_path / "out", "--quiet")
    assert_error(code, err, f"${var} = '{raw}'")
    guard.check()
