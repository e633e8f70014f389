"""Default locations: packaged manifests, the datasets root's order of precedence, bad paths."""

from pathlib import Path

import pytest

from evaltool import paths
from evaltool.cli.main import main
from evaltool.errors import ConfigError


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    monkeypatch.delenv(paths.DATASETS_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path


def test_datasets_root_precedence(clean_env, monkeypatch):
    tmp = clean_env
    assert paths.cache_dir() == tmp / "xdg" / "evaltool"
    assert paths.datasets_root() == tmp / "xdg" / "evaltool" / "datasets"
    monkeypatch.setenv(paths.DATASETS_ENV, str(tmp / "env"))
    assert paths.datasets_root() == tmp / "env"
    assert paths.datasets_root(manifests=tmp / "m") == tmp / "m" / "build"
    assert paths.datasets_root(tmp / "flag", manifests=tmp / "m") == tmp / "flag"


def test_home_cache_when_xdg_is_unset_or_relative(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert paths.cache_dir() == tmp_path / ".cache" / "evaltool"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")  # the XDG spec says: ignore it
    assert paths.cache_dir() == tmp_path / ".cache" / "evaltool"


def test_a_file_as_datasets_root_or_manifest_folder_is_refused(clean_env, monkeypatch):
    f = clean_env / "afile"
    f.write_text("x")
    with pytest.raises(ConfigError, match=r"afile: the datasets root \(\$EVALTOOL_DATASETS\) is not a folder"):
        monkeypatch.setenv(paths.DATASETS_ENV, str(f))
        paths.datasets_root()
    with pytest.raises(ConfigError, match=r"afile: the datasets root is not a folder"):
        paths.datasets_root(f)
    with pytest.raises(ConfigError, match=r"nowhere: the manifest folder does not exist"):
        paths.manifest_dir(clean_env / "nowhere")


def test_manifests_ship_in_the_package():
    assert paths.PACKAGED_MANIFESTS.parent == Path(paths.__file__).parent / "datasets"
    assert {p.name for p in paths.PACKAGED_MANIFESTS.glob("*.yaml")} >= {"gen-r2r.yaml", "gen-rxr.yaml"}
    assert paths.manifest_dir() == paths.PACKAGED_MANIFESTS


def test_datasets_list_names_its_folders_and_refuses_bad_ones(clean_env, monkeypatch, capsys):
    monkeypatch.setenv(paths.DATASETS_ENV, str(clean_env / "built"))
    assert main(["datasets", "list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[:2] == [f"manifests: {paths.PACKAGED_MANIFESTS}", f"datasets root: {clean_env / 'built'}"]
    assert any(line.startswith("gen-r2r: ") for line in out) and "  val_unseen: " in "\n".join(out)
    assert main(["datasets", "--manifests", str(clean_env / "nowhere"), "list"]) == 2
    assert "the manifest folder does not exist" in capsys.readouterr().err
    (clean_env / "f").write_text("")
    assert main(["datasets", "list", "--out", str(clean_env / "f")]) == 2
    assert capsys.readouterr().err.strip().endswith("f: the datasets root is not a folder")


def test_run_flags_reach_the_config(clean_env, capsys):
    f = clean_env / "f"
    f.write_text("")
    assert main(["run", "--datasets-root", str(f), "--limit", "1", "--quiet"]) == 2
    assert capsys.readouterr().err.strip().endswith("f: the datasets root is not a folder")
    assert main(["run", "--manifests", str(clean_env / "nowhere"), "--limit", "1", "--quiet"]) == 2
    assert "the manifest folder does not exist" in capsys.readouterr().err
