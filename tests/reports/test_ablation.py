"""Ablation reports from per-episode rows: LaTeX well-formed and equal to the CSV, refusals, failures."""

from __future__ import annotations

import csv
import io
import re

import pytest

from evaltool.errors import DataError
from evaltool.reports.ablation import Cell, build_table
from evaltool.reports.ablation_formats import format_csv, format_latex, format_markdown
from evaltool.reports.run_data import load_run_data
from tests.reports.fake_runs import fake_run


def _tests_of(md: str, row: str) -> str:
    """The paired-test lines of a row in the markdown, joined with "; "."""
    lines = md.splitlines()
    i = lines.index(f"- {row} (s):")
    out = []
    for x in lines[i + 1:]:
        if not x.startswith("  - "):
            break
        out.append(x[4:])
    return "; ".join(out)


def _table(tmp_path, srs_a, srs_b, **kw):
    a = load_run_data(fake_run(tmp_path / "a", srs_a))
    b = load_run_data(fake_run(tmp_path / "b", srs_b, **kw))
    cells = {("default", "s"): Cell("default", "s", ("sr", "spl", "ne"), paper={"sr": 0.428}, run=a),
             ("other_row", "s"): Cell("other_row", "s", ("sr", "spl", "ne"), run=b),
             ("later", "s"): Cell("later", "s", ("sr", "spl", "ne"), missing="segmenter 'sam3' is not registered yet")}
    return build_table("t_1", "A & B table", "default", [("s", ("sr", "spl", "ne"))], ["default", "other_row", "later"],
                       cells, paper_source="the paper", n_boot=300)


def test_latex_is_well_formed_and_equals_the_csv(tmp_path):
    t = _table(tmp_path, [1, 1, 1, 0, 1, 1], [1, 0, 0, 0, 1, 0])
    tex = format_latex(t)
    body = re.sub(r"\\[{}%&_$#]", "", tex)
    assert body.count("{") == body.count("}")
    assert tex.count(r"\begin{") == tex.count(r"\end{") and r"\begin{tabular}" in tex
    assert [r for r in ("toprule", "midrule", "bottomrule") if "\\" + r in tex] == ["toprule", "midrule", "bottomrule"]
    assert tex.index(r"\toprule") < tex.index(r"\midrule") < tex.index(r"\bottomrule")
    assert r"A \& B table" in tex and r"tab:t-1" in tex
    ncols = len(re.search(r"\\begin\{tabular\}\{(\w+)\}", tex).group(1))
    lines = [x for x in tex.splitlines() if x.endswith(r"\\")]
    assert all(x.count(" & ") + 1 == ncols for x in lines)
    rows = list(csv.DictReader(io.StringIO(format_csv(t))))
    for line in lines[1:]:
        cells = [c.strip() for c in line[:-2].split(" & ")]
        name = cells[0].replace(" (default)", "").replace(r"\_", "_")
        for k, metric in enumerate(("sr", "spl", "ne")):
            rec = next(r for r in rows if r["row"] == name and r["metric"] == metric)
            shown = cells[3 + 2 * k]  # row, n, stand-ins, then (ours, paper) per metric
            if rec["status"] == "missing":
                assert "missing" in shown
                continue
            scale = 100 if metric != "ne" else 1
            nums = [float(x) for x in re.findall(r"-?\d+\.\d+", shown)]
            want = [float(rec[c]) * scale for c in ("value", "ci95_lo", "ci95_hi")]
            assert nums == pytest.approx(want, abs=0.051 if scale == 100 else 0.0051)
            paper = cells[4 + 2 * k]
            assert (paper == "--") == (rec["paper"] == "")


def test_csv_has_the_paper_column_and_paired_tests(tmp_path):
    t = _table(tmp_path, [1] * 8, [0] * 8)
    rows = list(csv.DictReader(io.StringIO(format_csv(t))))
    sr_default = next(r for r in rows if r["row"] == "default" and r["metric"] == "sr")
    assert float(sr_default["paper"]) == 0.428 and sr_default["status"] == "default"
    sr_b = next(r for r in rows if r["row"] == "other_row" and r["metric"] == "sr")
    assert float(sr_b["diff_vs_default"]) == -1.0 and float(sr_b["mcnemar_p"]) == pytest.approx(2 / 2**8)
    missing = next(r for r in rows if r["row"] == "later")
    assert missing["status"] == "missing" and "sam3" in missing["missing_reason"]
    md = format_markdown(t)
    line = _tests_of(md, "other_row")
    assert "ΔSR -100.0 [-100.0, -100.0], exact McNemar p=0.008 (b=0, c=8, n=8); distinguishable: yes" in line
    assert "| later | MISSING |" in md and "sam3" in md


def test_failure_breakdown_counts_every_episode(tmp_path):
    t = _table(tmp_path, [1, 1, 1, 1], [1, 0, 0, 0])
    c = t.cells[("other_row", "s")]
    assert sum(c.failures.values()) == 4 and c.failures["success"] == 1
    assert c.failures["stopped too far"] == 2 and c.failures["stuck"] == 1  # episode 3 hit the limit stuck


@pytest.mark.parametrize("kw, what", [({"success_distance": 1.0}, "success_distance"), ({"split": "test"}, "split"),
                                      ({"cache_key": "other"}, "dataset"), ({"ids": ["1", "2", "3", "9"]}, "episode sets")])
def test_tables_refuse_runs_that_differ(tmp_path, kw, what):
    with pytest.raises(DataError, match=what):
        _table(tmp_path, [1, 1, 1, 1], [1, 0, 0, 0], **kw)


def test_report_command_refuses_different_success_distances(tmp_path, capsys):
    import json

    from evaltool.cli.main import main

    dirs = []
    for name, sd in (("a", 3.0), ("b", 1.0)):
        d = fake_run(tmp_path / name, [1, 0], success_distance=sd)
        (d / "summary.json").write_text(json.dumps({"metrics": {"sr": 0.5}, "ci95": {}, "episodes": 2, "dtw": "exact",
                                                    "distance": "logged", "schema_version": 1}))
        dirs.append(str(d))
    assert main(["report", *dirs]) == 2
    err = capsys.readouterr().err
    assert "success_distance: 3.0" in err and "1.0" in err and len(err.strip().splitlines()) == 1


def test_perception_metrics_pool_the_per_episode_counts():
    from evaltool.reports.episode_values import aggregate, failure_category

    rows = [{"episode_id": "1", "perception": {"triggers": 4, "correct_triggers": 3, "appearance_events": 3,
                                               "triggered_events": 3, "localization_error_mean": 0.1, "matched_entries": 1}},
            {"episode_id": "2", "perception": {"triggers": 0, "correct_triggers": 0, "appearance_events": 5,
                                               "triggered_events": 0, "localization_error_mean": None, "matched_entries": 0}},
            {"episode_id": "3", "perception": {"triggers": 6, "correct_triggers": 3, "appearance_events": 4,
                                               "triggered_events": 3, "localization_error_mean": 0.4, "matched_entries": 3}}]
    p, p_ci, n = aggregate(rows, "trigger_precision", n_boot=200)
    assert p == pytest.approx(6 / 10) and n == 3 and p_ci[0] <= p <= p_ci[1]
    assert aggregate(rows, "trigger_recall", n_boot=200)[0] == pytest.approx(6 / 12)
    assert aggregate(rows, "loc_error", n_boot=200)[0] == pytest.approx((0.1 + 3 * 0.4) / 4)
    never = {"sr": 0.0, "reason": "step-limit", "perception": {"queried_landmarks": 2, "never_localized_share": 1.0}}
    assert failure_category(never) == "landmark never grounded"


@pytest.mark.parametrize("n", [1, 3, 5])
def test_too_few_episodes_is_never_distinguishable(tmp_path, n):
    """ΔSR -100 at n=3 (McNemar p=0.25) and n=1 (p=1) used to print "distinguishable: yes" from a
    degenerate bootstrap interval; below 6 episodes neither paired test can reject at alpha 0.05."""
    t = _table(tmp_path, [1] * n, [0] * n)
    md = format_markdown(t)
    line = _tests_of(md, "other_row")
    p = min(1.0, 2 / 2**n)
    assert "ΔSR -100.0" in line and f"exact McNemar p={p:.3f} (b=0, c={n}, n={n})" in line
    assert "distinguishable: yes" not in line
    assert f"distinguishable: too few episodes (n={n} < 6)" in line
    assert "Wilcoxon signed-rank" in line and "ΔSPL" in line and "ΔNE" in line
    rows = list(csv.DictReader(io.StringIO(format_csv(t))))
    sr = next(r for r in rows if r["row"] == "other_row" and r["metric"] == "sr")
    assert sr["test"] == "exact McNemar" and float(sr["p_value"]) == pytest.approx(p)
    assert sr["distinguishable"] == "too few episodes"
    if n == 1:  # a single episode has no interval: no brackets, empty CSV cells
        assert sr["ci95_lo"] == "" and sr["diff_ci95_lo"] == ""
        assert "| other_row | 1 | S1 | 0.0 | 0.0 | 4.00 |" in md and "ΔSR -100.0, exact" in line


def test_a_rejecting_test_is_distinguishable_and_named_in_every_format(tmp_path):
    t = _table(tmp_path, [1] * 8, [0] * 8)
    md = format_markdown(t)
    line = _tests_of(md, "other_row")
    assert f"exact McNemar p={2 / 256:.3f} (b=0, c=8, n=8); distinguishable: yes" in line
    # NE: 1.0 -> 4/5/6 m on every episode (mean +3.875), 8 positive differences: Wilcoxon p = 2/256
    assert "ΔNE +3.88 [" in line and f"Wilcoxon signed-rank p={2 / 256:.3f} (8 non-zero of n=8); distinguishable: yes" in line
    rows = list(csv.DictReader(io.StringIO(format_csv(t))))
    ne = next(r for r in rows if r["row"] == "other_row" and r["metric"] == "ne")
    assert ne["test"] == "Wilcoxon signed-rank" and ne["distinguishable"] == "yes"
    default = next(r for r in rows if r["row"] == "default" and r["metric"] == "ne")
    assert default["test"] == "" and default["distinguishable"] == ""
