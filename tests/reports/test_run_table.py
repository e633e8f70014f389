import json

import pytest

from evaltool.ablate.suite import PACKAGED_TABLES
from evaltool.errors import ConfigError, DataError
from evaltool.reports.run_table import format_run_table, load_run
from evaltool.reports.score_format import format_json
from evaltool.scoring import ScoreOptions, score
from tests.factories import make_episode, make_trajectory, straight_line


def _run_folder(tmp_path, name, stop_at, dtw="exact", manifest=None):
    eps = [make_episode(str(i), goal=(0, 0, -5), gt_locations=straight_line((0, 0, 0), (0, 0, -5))) for i in range(4)]
    preds = {str(i): make_trajectory(str(i), straight_line((0, 0, 0), (0, 0, -stop_at[i]))) for i in range(4)}
    d = tmp_path / name
    d.mkdir()
    (d / "summary.json").write_text(format_json(score(eps, preds, ScoreOptions(dtw=dtw, n_boot=50))))
    if manifest is not None:
        (d / "manifest.json").write_text(json.dumps(manifest))
    return d


def test_table_shows_measured_values_with_direction_and_ci(tmp_path):
    a = _run_folder(tmp_path, "a", [5, 5, 1, 1], manifest={"policy": {"name": "x"}, "stand_ins": ["oracle decisions"]})
    b = _run_folder(tmp_path, "b", [5, 5, 5, 1], manifest={"policy": {"name": "y"}})
    rows = [load_run(a, label_key="policy.name"), load_run(b, label_key="policy.name")]
    assert rows[0].metrics["sr"] == 0.5 and rows[1].metrics["sr"] == 0.75
    md = format_run_table(rows, ["sr", "ne"], "md")
    assert "| run | episodes | stand-ins | SR ↑ | NE ↓ |" in md
    # each run its own stand-ins: x used the oracle (S1), y none
    assert "| x | 4 | S1 | 50.0 [" in md and "| y | 4 | none | 75.0 [" in md
    assert "stand-ins (column stand-ins): S1: oracle decisions" in md
    csv_text = format_run_table(rows, ["sr"], "csv")
    assert csv_text.splitlines()[1].startswith("x,4,0.5,") and csv_text.splitlines()[1].endswith(",oracle decisions")
    assert csv_text.splitlines()[0].endswith(",stand_ins") and csv_text.splitlines()[2].endswith(",")
    assert r"SR $\uparrow$" in format_run_table(rows, ["sr"], "tex")


def test_runs_with_different_metric_definitions_are_refused(tmp_path):
    a = _run_folder(tmp_path, "a", [5, 5, 1, 1])
    b = _run_folder(tmp_path, "b", [5, 5, 1, 1], dtw="fastdtw")
    with pytest.raises(ConfigError, match="not comparable.*dtw: 'exact' in a vs 'fastdtw' in b"):
        format_run_table([load_run(a), load_run(b)], ["ndtw"])


def test_not_a_run_folder(tmp_path):
    with pytest.raises(DataError, match="no summary.json"):
        load_run(tmp_path)


def test_reference_values_get_their_own_labelled_column(tmp_path):
    from evaltool.reports.run_table import attach_reference, load_reference

    a = _run_folder(tmp_path, "frontier", [5, 5, 1, 1])
    ref = tmp_path / "paper.yaml"
    ref.write_text("source: the paper\nrows:\n  frontier: {sr: 0.352}\n")
    source, values = load_reference(ref)
    md = format_run_table(attach_reference([load_run(a)], values), ["sr"], "md", reference_source=source)
    assert "| run | episodes | stand-ins | SR ↑ | SR (paper) |" in md
    assert "| frontier | 4 | none | 50.0 [" in md and "| 35.2 |" in md
    assert "(paper) columns: the paper; reported values, not measured here" in md
    ref.write_text("source: x\nrows:\n  frontier: {sr: 35.2}\n")
    with pytest.raises(DataError, match="rates as fractions"):
        load_reference(ref)


def test_the_shipped_paper_reference_file_loads():
    from evaltool.reports.run_table import load_reference

    source, rows = load_reference(PACKAGED_TABLES / "paper_waypoints.yaml")
    assert rows["frontier+front+sides"]["sr"] == 0.428 and "paper" in source
