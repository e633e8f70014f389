"""The semantic table's perception cost columns: calls, image-encoder and prompt-decoder passes per episode."""

from __future__ import annotations

import json

import pytest

from evaltool.ablate.suite import PACKAGED_TABLES, load_table
from evaltool.metrics.registry import METRICS
from evaltool.reports.ablation import Cell, build_table
from evaltool.reports.ablation_formats import format_markdown
from evaltool.reports.episode_values import aggregate, row_value
from evaltool.reports.run_data import load_run_data
from tests.reports.fake_runs import fake_run

#: the perception cost metrics: a mean per episode, 0 in a row without semantics
COST_METRICS = tuple(n for n, spec in METRICS.items() if spec.absent == 0.0)


def _with_cost(run, blocks):
    rows_file = run / "per_episode.jsonl"
    rows = [json.loads(x) for x in rows_file.read_text().splitlines()]
    for r, b in zip(rows, blocks, strict=True):
        if b is not None:
            r["perception"] = b
    rows_file.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return run


def test_cost_per_episode_is_a_mean_and_zero_without_semantics():
    rows = [{"episode_id": "1", "status": "ok", "perception": {"segmentation_calls": 2, "encoder_passes": 2, "decoder_passes": 70}},
            {"episode_id": "2", "status": "ok", "perception": {"segmentation_calls": 4, "encoder_passes": 4, "decoder_passes": 140}},
            {"episode_id": "3", "status": "ok"},  # scope none: nothing segmented
            {"episode_id": "4", "status": "failed"}]  # no outcome: not counted as 0
    assert row_value(rows[2], "decoder_passes") == 0.0 and row_value(rows[3], "decoder_passes") is None
    value, _, n = aggregate(rows, "decoder_passes", n_boot=50)
    assert value == pytest.approx((70 + 140 + 0) / 3) and n == 3
    assert set(COST_METRICS) == {"segmentation_calls", "encoder_passes", "decoder_passes"}


def test_semantic_table_shows_cost_beside_sr(tmp_path):
    table = load_table(PACKAGED_TABLES / "semantic.yaml")
    assert table.splits[0].metrics[:1] == ("sr",) and set(COST_METRICS) <= set(table.splits[0].metrics)
    dense = _with_cost(fake_run(tmp_path / "dense", [1, 0, 1]),
                       [{"segmentation_calls": 3, "encoder_passes": 3, "decoder_passes": 105}] * 3)
    inst = _with_cost(fake_run(tmp_path / "inst", [1, 1, 0]),
                      [{"segmentation_calls": 2, "encoder_passes": 2, "decoder_passes": 4}] * 3)
    none = fake_run(tmp_path / "none", [0, 1, 0])
    metrics = ("sr", *COST_METRICS)
    cells = {(r, "s"): Cell(r, "s", metrics, run=load_run_data(d)) for r, d in (("dense", dense), ("inst", inst), ("none", none))}
    t = build_table("semantic", "Semantic", "inst", [("s", metrics)], ["dense", "inst", "none"], cells, n_boot=50)
    md = format_markdown(t)
    assert "seg. calls ↓" in md and "img-enc. passes ↓" in md and "prompt-dec. passes ↓" in md
    line = next(x for x in md.splitlines() if x.startswith("| dense |"))
    assert "| 3.00 " in line and "| 105.00 " in line
    assert "| 0.00 " in next(x for x in md.splitlines() if x.startswith("| none |"))
