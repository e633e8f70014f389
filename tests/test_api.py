"""The top-level API (`import evaltool`): its names, its errors, and the examples of docs/api.md, run."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import evaltool
from evaltool.cli.main import main
from evaltool.errors import ConfigError, DataError
from tests.ablate.conftest import MANIFEST
from tests.factories import write_gt_replay

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "api.md"


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, shared_data):
    """A folder as docs/api.md assumes it: R2R-CE Val-Unseen files, gt-replaying predictions for 8 episodes,
    the MP3D graphs, and two run folders of a small generated benchmark."""
    from evaltool.datasets.builder import build_datasets

    work = tmp_path_factory.mktemp("api")
    base = shared_data / "r2r_ce" / "val_unseen"
    for name in ("val_unseen.json.gz", "val_unseen_gt.json.gz"):
        (work / name).symlink_to(base / name)
    (work / "mp3d_graphs").symlink_to(shared_data / "mp3d_graphs")
    write_gt_replay(base / "val_unseen_gt.json.gz", work / "preds.json", 8)
    mdir = work / "manifests"
    mdir.mkdir()
    (mdir / "test-two.yaml").write_text(MANIFEST)
    build_datasets(benchmark="test-two", split="val_unseen", manifest_dir=mdir, out_root=work / "build")
    for policy, out in (("reference", "ref"), ("sparsenav-oracle", "oracle")):
        assert main(["run", "--benchmark", "test-two", "--split", "val_unseen", "--policy", policy, "--limit", "3",
                     "--manifests", str(mdir), "--datasets-root", str(work / "build"), "--out", str(work / "runs" / out),
                     "--quiet"]) == 0
    return work


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_doc_has_examples():
    assert len(_blocks()) >= 4


@pytest.mark.parametrize("index", range(4))
def test_the_doc_examples_run(workspace, index):
    code = _blocks()[index]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], cwd=workspace, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip()


def test_import_evaltool_is_light_and_lists_its_api():
    code = "import sys, evaltool; print(sorted(m for m in sys.modules if m.startswith('evaltool'))); print(dir(evaltool))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    loaded, names = done.stdout.splitlines()
    assert loaded == "['evaltool']"
    assert names == str(["Run", "ScoreOptions", "__version__", "compare", "load_run", "score", "score_files"])
    with pytest.raises(AttributeError, match="no attribute 'scor'"):
        evaltool.scor  # noqa: B018


def test_score_files_equals_the_cli(workspace, capsys):
    w = workspace
    api = evaltool.score_files(w / "val_unseen.json.gz", w / "val_unseen_gt.json.gz", w / "preds.json", subset=True, n_boot=50)
    capsys.readouterr()
    assert main(["score", "--episodes", str(w / "val_unseen.json.gz"), "--gt", str(w / "val_unseen_gt.json.gz"),
                 "--predictions", str(w / "preds.json"), "--subset", "--bootstrap", "50", "--format", "json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    assert api.to_json_dict()["metrics"] == cli["metrics"] and api.episodes == cli["episodes"] == 8
    assert {"ndtw", "sdtw", "cls"} <= set(api.metrics)  # the gt paths are attached


def test_load_run_gives_the_rows_and_compare_the_table(workspace):
    ref = evaltool.load_run(workspace / "runs" / "ref")
    assert len(ref.rows) == 3 and [r["episode_id"] for r in ref.rows] == ref.column("episode_id")
    assert ref.metrics["sr"] == pytest.approx(sum(ref.column("sr")) / 3)
    assert ref.stand_ins and any("reference" in s for s in ref.stand_ins)
    table = evaltool.compare([ref, workspace / "runs" / "oracle"], metrics=("sr", "spl"), labels=["a", "b"])
    assert table.splitlines()[0].startswith("| run | episodes | stand-ins | SR")
    assert "| a | 3 |" in table and "| b | 3 |" in table


@pytest.mark.bad_input("inputs", "library")
@pytest.mark.parametrize("call, error, says", [
    (lambda w: evaltool.score_files(w / "val_unseen.json.gz", w / "val_unseen_gt.json.gz", w / "preds.json", succes_distance=3),
     ConfigError, "unknown setting 'succes_distance'; valid: distance, dtw, metrics,"),
    (lambda w: evaltool.score_files(w / "val_unseen.json.gz", w / "val_unseen_gt.json.gz", w / "preds.json", subset=True,
                                    success_distance=-1), ConfigError, "success-distance = -1"),
    (lambda w: evaltool.load_run(w / "nope"), DataError, "not a run folder"),
    (lambda w: evaltool.compare([]), ConfigError, "give at least one run"),
    (lambda w: evaltool.compare([w / "runs" / "ref"], labels=["a", "b"]), ConfigError, "2 labels for 1 runs"),
    (lambda w: evaltool.compare([w / "runs" / "ref"], fmt="html"), ConfigError, "unknown table format 'html'"),
])
def test_bad_calls_raise_the_cli_message(workspace, call, error, says):
    with pytest.raises(error) as err:
        call(workspace)
    assert says in str(err.value)
