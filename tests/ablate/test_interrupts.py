"""SIGTERM / SIGINT of ``evaltool ablate`` (local executor, ``--jobs 1`` and ``--jobs 2``, real
subprocesses): every unfinished run's manifest says ``interrupted``, no worker is left running, and
rerunning the same command gives exactly the uninterrupted session's files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from evaltool.ablate.runner import AblateOptions, run_ablations
from tests.ablate.conftest import write_table
from tests.signal_helpers import HOW, left_in_group, manifest, rows, start, stop, wait_for


def _options(two_bench, out) -> AblateOptions:
    mdir, root = two_bench
    return AblateOptions(out=str(out), manifest_dir=str(mdir), datasets_root=str(root), progress=False, n_boot=200,
                         jobs=1, episodes=None)


@pytest.fixture(scope="module")
def whole(two_bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("abl-int") / "whole"
    table = write_table(out.parent / "tiny.yaml")
    return table, run_ablations([table], _options(two_bench, out))


def _row_files(out: Path) -> list[Path]:
    return sorted((out / "runs").glob("*/*/per_episode.jsonl")) if (out / "runs").is_dir() else []


def _finished(out: Path) -> int:
    return sum(p.read_text().count("\n") for p in _row_files(out))


@pytest.mark.slow
@pytest.mark.bad_input("signals", "ablate")
@pytest.mark.parametrize("jobs, how", [(1, "SIGTERM"), (1, "SIGINT"), (2, "SIGTERM"), (2, "SIGINT")])
def test_a_signalled_ablation_is_interrupted_and_resumes_exactly(jobs, how, whole, two_bench, tmp_path):
    table, res = whole
    mdir, root = two_bench
    out = tmp_path / "abl"
    proc = start("ablate", table, "--episodes", "all", "--jobs", jobs, "--quiet", "--out", out, "--manifest-dir", mdir,
                 "--datasets-root", root, "--bootstrap", "200")
    wait_for(proc, lambda: _finished(out) >= 2, "two episodes finished")
    code, err = stop(proc, how)
    assert code == 128 + HOW[how][0], err
    line = err.strip().splitlines()[-1]
    assert f"interrupted by {how}" in line and "rerun the same command to resume" in line and "Traceback" not in err
    assert left_in_group(proc.pid) == []  # the workers (--jobs 2) ended with the parent
    folders = [p.parent for p in _row_files(out)]
    assert len(folders) == 2
    for d in folders:
        m = manifest(d)
        assert m["status"] == "interrupted" and m["interrupted_by"] == how
        assert m["counts"]["completed"] + m["counts"]["failed"] == len(rows(d / "per_episode.jsonl"))
    assert 2 <= _finished(out) < 12

    resumed = run_ablations([table], _options(two_bench, out))
    assert resumed.episodes_resumed >= 2 and resumed.episodes_run + resumed.episodes_resumed == 12
    for st in resumed.runs.values():
        ref = res.runs[st.key].out
        assert manifest(st.out)["status"] == "complete"
        assert rows(st.out / "per_episode.jsonl") == rows(ref / "per_episode.jsonl")
        for name in ("predictions.json", "trajectories.jsonl"):
            assert (st.out / name).read_bytes() == (ref / name).read_bytes(), name
        a, b = (json.loads((d / "summary.json").read_text()) for d in (st.out, ref))
        assert a["metrics"] == b["metrics"]
