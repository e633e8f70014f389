"""Exact results under hostile but valid inputs: per-episode independence, habitat's non-finite
semantics, the strict success threshold."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.adversarial.conftest import run_cli, write_files


def _rows(capsys, f, tmp_path, *extra, name="rows.jsonl"):
    rows = tmp_path / name
    code, out, err = run_cli(capsys, *f.score_args("--per-episode", str(rows), "--format", "json", *extra))
    assert code == 0, err
    return {r["episode_id"]: r for r in map(json.loads, rows.read_text().splitlines())}, json.loads(out)


def test_a_far_off_episode_changes_no_other_episode(real, tmp_path, capsys):
    """One episode wanders 50 km away (valid, under the 100 km bound): every other episode's PL, SPL,
    CLS, nDTW... stay bit-identical (no running sum across episodes)."""
    eps, gt, preds = real.copy()
    clean, _ = _rows(capsys, write_files(tmp_path / "a", eps, gt, preds), tmp_path, name="a.jsonl")
    far = json.loads(json.dumps(preds))
    far["3"][-2]["position"] = [5.0e4, 0.0, 5.0e4]
    rows, result = _rows(capsys, write_files(tmp_path / "b", eps, gt, far), tmp_path, name="b.jsonl")
    for k in clean:
        if k != "3":
            assert rows[k] == clean[k], k
    assert rows["3"]["pl"] > 1.4e5 and rows["3"]["sr"] == clean["3"]["sr"] == 1.0  # it came back and stopped
    assert rows["3"]["spl"] < 1e-3 and result["excluded"]["sr"] == 0


def test_scoring_a_subset_gives_the_same_rows(real, tmp_path, capsys):
    """An episode's values do not depend on which other episodes are scored with it."""
    eps, gt, preds = real.copy()
    full, _ = _rows(capsys, write_files(tmp_path / "a", eps, gt, preds), tmp_path, name="a.jsonl")
    some = {k: preds[k] for k in ("2", "5")}
    part, result = _rows(capsys, write_files(tmp_path / "b", eps, gt, some), tmp_path, "--subset", name="b.jsonl")
    assert part == {k: full[k] for k in ("2", "5")} and result["episodes"] == 2


def test_unreachable_end_on_the_graph_is_a_failure(real, tmp_path, capsys):
    """graph:DIR with an end point on a node no edge reaches: NE = inf is excluded from NE and counted,
    but SR, SPL and SDTW are 0 for that episode (habitat: inf < 3 is false), never dropped."""
    eps, gt, preds = real.copy()
    scan = "zsNo4HB9uLZ"
    graph = json.loads((real.graphs / f"{scan}.json").read_text())
    end = [20.0, 0.0, 20.0]  # inside the scan's bounds, on an island node
    graph["nodes"]["island"] = end
    gdir = tmp_path / "graphs"
    gdir.mkdir()
    (gdir / f"{scan}.json").write_text(json.dumps(graph))
    (gdir / "TbHJrupSAjP.json").write_text((real.graphs / "TbHJrupSAjP.json").read_text())
    preds["1"].append({"position": end, "heading": 0.0, "stop": True})
    preds["1"][-2]["stop"] = False
    f = write_files(tmp_path / "in", eps, gt, preds)
    rows, result = _rows(capsys, f, tmp_path, "--distance", f"graph:{gdir}")
    assert rows["1"]["ne"] is None  # inf, written as null
    assert rows["1"]["sr"] == 0.0 and rows["1"]["spl"] == 0.0 and rows["1"]["sdtw"] == 0.0
    assert result["excluded"]["ne"] == 1 and result["excluded"]["sr"] == 0 and result["excluded"]["spl"] == 0
    assert result["metrics"]["sr"] == pytest.approx(np.mean([rows[k]["sr"] for k in rows]))
    assert result["metrics"]["ne"] == pytest.approx(np.mean([rows[k]["ne"] for k in rows if k != "1"]))


def test_success_threshold_is_strict(real, tmp_path, capsys):
    """An end exactly at the success distance fails (VLN-CE: NE < 3 m)."""
    eps, gt, preds = real.copy()
    f = write_files(tmp_path / "in", eps, gt, preds)
    rows, _ = _rows(capsys, f, tmp_path)
    ne = rows["2"]["ne"]
    assert rows["2"]["sr"] == 1.0 and ne > 0
    at, _ = _rows(capsys, f, tmp_path, "--success-distance", repr(ne), name="at.jsonl")
    assert at["2"]["sr"] == 0.0 and at["2"]["spl"] == 0.0
    above, _ = _rows(capsys, f, tmp_path, "--success-distance", repr(float(np.nextafter(ne, np.inf))), name="above.jsonl")
    assert above["2"]["sr"] == 1.0


def test_no_stop_is_a_failure_even_on_the_goal(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    preds["1"][-1]["stop"] = False
    rows, _ = _rows(capsys, write_files(tmp_path / "in", eps, gt, preds), tmp_path)
    assert rows["1"]["sr"] == 0.0 and rows["1"]["spl"] == 0.0 and rows["1"]["sdtw"] == 0.0 and rows["1"]["osr"] == 1.0


def test_bootstrap_zero_gives_a_point_interval_and_says_so(files, capsys):
    code, out, _ = run_cli(capsys, "score", "--episodes", files.episodes, "--gt", files.gt, "--predictions", files.predictions,
                           "--bootstrap", "0", "--format", "json")
    result = json.loads(out)
    assert code == 0 and result["bootstrap"]["resamples"] == 0
    assert result["ci95"]["ne"] == [result["metrics"]["ne"]] * 2
