"""The ``evaltool score`` contract: JSON keys, exit status 2 with one line, the real-data perfect agent."""

import gzip
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from evaltool.cli.main import main
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
from tests.adversarial.conftest import run_cli as run_in_process


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "evaltool", *args], capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def val_unseen(shared_data):
    base = shared_data / "r2r_ce" / "val_unseen"
    return base / "val_unseen.json.gz", base / "val_unseen_gt.json.gz"


@pytest.fixture(scope="module")
def perfect_predictions(val_unseen, tmp_path_factory):
    """A perfect agent replaying the real gt locations and calling STOP at the end."""
    gt = json.loads(gzip.open(val_unseen[1]).read())
    preds = {
        k: [{"position": p, "heading": 0.0, "stop": i == len(v["locations"]) - 1} for i, p in enumerate(v["locations"])]
        for k, v in gt.items()
    }
    path = tmp_path_factory.mktemp("pred") / "perfect.json"
    path.write_text(json.dumps(preds))
    return path


def test_perfect_agent_scores_sr_1_and_ndtw_1_on_every_real_episode(val_unseen, perfect_predictions, tmp_path):
    rows = tmp_path / "rows.jsonl"
    code, out, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]),
                             "--predictions", str(perfect_predictions), "--format", "json", "--per-episode", str(rows))
    assert code == 0, err
    result = json.loads(out)
    assert result["episodes"] == 1839 and result["distance"] == "euclidean" and result["dtw"] == "fastdtw"
    assert result["d0"] == "info.geodesic_distance"
    assert set(result["metrics"]) == {"sr", "spl", "ne", "osr", "oracle_ne", "ndtw", "sdtw", "cls", "pl", "steps"}
    assert set(result["ci95"]) == set(result["metrics"]) and set(result["excluded"]) == set(result["metrics"])
    per = [json.loads(line) for line in rows.read_text().splitlines()]
    assert len(per) == 1839
    assert all(r["sr"] == 1.0 for r in per)
    assert all(r["ndtw"] == pytest.approx(1.0, abs=1e-12) for r in per)
    assert result["metrics"]["sdtw"] == pytest.approx(1.0)
    # PL is the 3-D length: 0.25 m per forward step on the flat, more where the follower climbs stairs
    gt = json.loads(gzip.open(val_unseen[1]).read())
    lengths = [np.linalg.norm(np.diff(np.array(v["locations"]), axis=0), axis=1).sum() for v in gt.values()]
    assert result["metrics"]["pl"] == pytest.approx(float(np.mean(lengths)), rel=1e-9)
    assert result["metrics"]["pl"] > 0.25 * result["metrics"]["steps"]


def _vlnce_spl(episodes_file, gt_file):
    """SPL of the gt replay as habitat-lab's SPL measure computes it, written here from the raw files with
    the standard library only: success = d(p_T, g) < 3 m, d0 = info.geodesic_distance, PL = the summed
    step lengths, SPL = success * d0 / max(d0, PL)."""
    episodes = json.loads(gzip.open(episodes_file).read())["episodes"]
    gt = json.loads(gzip.open(gt_file).read())
    out = {}
    for e in episodes:
        locs = gt[str(e["episode_id"])]["locations"]
        length = sum(math.dist(a, b) for a, b in zip(locs, locs[1:], strict=False))
        success = math.dist(locs[-1], e["goals"][0]["position"]) < 3.0
        d0 = e["info"]["geodesic_distance"]
        out[str(e["episode_id"])] = success * d0 / max(d0, length)
    return out


def test_gt_replay_spl_uses_the_episodes_geodesic_d0(val_unseen, perfect_predictions, tmp_path):
    rows = tmp_path / "rows.jsonl"
    code, out, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]),
                             "--predictions", str(perfect_predictions), "--format", "json", "--per-episode", str(rows),
                             "--bootstrap", "0")
    assert code == 0, err
    expected = _vlnce_spl(*val_unseen)
    mean = sum(expected.values()) / len(expected)
    # the discretized gt path is a little longer than the geodesic: 96.3, not 100 (and not the 80.9 of a
    # straight-line d0)
    assert 0.963 < mean < 0.964
    result = json.loads(out)
    assert result["metrics"]["spl"] == pytest.approx(mean, rel=1e-12)
    per = {r["episode_id"]: r for r in map(json.loads, rows.read_text().splitlines())}
    assert all(per[k]["spl"] == pytest.approx(v, rel=1e-12) for k, v in expected.items())
    assert {r["d0_source"] for r in per.values()} == {"info.geodesic_distance"}
    assert not any("SPL d0" in n for n in result["notes"])


def test_fastdtw_reproduces_vlnce_on_real_episodes(val_unseen):
    fastdtw_pkg = pytest.importorskip("fastdtw")
    from evaltool.data.trajectory import Trajectory
    from evaltool.scoring import ScoreOptions, score

    episodes = attach_gt(read_episodes(val_unseen[0])[:60], read_gt(val_unseen[1]), gt_path=val_unseen[1])
    rng = np.random.default_rng(0)
    preds = {}
    for ep in episodes:  # a noisy agent that wanders off the gt path and stops short
        locs = ep.gt_locations[: max(2, int(len(ep.gt_locations) * 0.7))]
        noisy = locs + rng.normal(scale=0.4, size=locs.shape) * np.array([1, 0, 1])
        noisy[0] = ep.start_position
        preds[ep.episode_id] = Trajectory(ep.episode_id, noisy, stop_called=True)
    result = score(episodes, preds, ScoreOptions(n_boot=10))  # the default DTW is VLN-CE's
    assert result.dtw == "fastdtw"
    exact = score(episodes, preds, ScoreOptions(dtw="exact", n_boot=10))
    assert exact.metrics["ndtw"] > result.metrics["ndtw"]  # FastDTW is an upper bound of DTW

    def euclid(a, b):
        return np.linalg.norm(np.array(a) - np.array(b), ord=2)

    for row, ep in zip(result.per_episode, episodes, strict=True):
        dist = fastdtw_pkg.fastdtw(preds[ep.episode_id].positions.tolist(), ep.gt_locations.tolist(), dist=euclid)[0]
        expected = np.exp(-dist / (len(ep.gt_locations) * 3.0))
        assert row.metrics["ndtw"] == pytest.approx(expected, rel=1e-12)


def test_graph_distance_on_real_graphs(val_unseen, perfect_predictions, shared_data):
    code, out, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]),
                             "--predictions", str(perfect_predictions), "--format", "json",
                             "--distance", f"graph:{shared_data / 'mp3d_graphs'}")
    assert code == 0, err
    result = json.loads(out)
    assert result["distance"].startswith("graph:")
    # the perfect agent's endpoint snaps to another node than the goal in a few episodes: the graph
    # provider then measures a detour through the graph (see docs/scoring.md)
    assert 0.99 < result["metrics"]["sr"] <= 1.0
    # d0 is the episode's geodesic distance whatever the provider: SPL 96.3 less the 9 graph failures
    assert result["d0"] == "info.geodesic_distance"
    assert 0.955 < result["metrics"]["spl"] < 0.9635


def _one_line_error(code, err, *fragments):
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0]


def test_missing_predictions_need_subset(val_unseen, tmp_path):
    gt = json.loads(gzip.open(val_unseen[1]).read())
    some = {k: [{"position": v["locations"][0], "stop": False}, {"position": v["locations"][-1], "stop": True}]
            for k, v in list(gt.items())[:5]}
    pred = tmp_path / "some.json"
    pred.write_text(json.dumps(some))
    args = ["score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]), "--predictions", str(pred)]
    code, _, err = run_cli(*args)
    _one_line_error(code, err, "no prediction for 1834 of 1839 episodes", "--subset")
    code, out, err = run_cli(*args, "--subset", "--format", "json")
    assert code == 0, err
    result = json.loads(out)
    assert result["episodes"] == 5 and result["subset"] is True and result["metrics"]["sr"] == 1.0
    assert any("scored 5 of 1839" in n for n in result["notes"])


def test_unknown_episode_and_bad_file_errors(val_unseen, tmp_path):
    pred = tmp_path / "unknown.json"
    pred.write_text(json.dumps({"999999": [{"position": [0, 0, 0], "stop": True}]}))
    code, _, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]),
                           "--predictions", str(pred), "--subset")
    _one_line_error(code, err, "unknown episode_ids: 999999")
    trunc = tmp_path / "trunc.json"
    trunc.write_text('{"1": [{"position": [0, 0')
    code, _, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]), "--predictions", str(trunc))
    _one_line_error(code, err, "trunc.json", "invalid JSON")


def test_debug_shows_the_traceback(tmp_path):
    code, _, err = run_cli("--debug", "score", "--episodes", str(tmp_path / "nope.json"), "--gt", "x", "--predictions", "y")
    assert code != 0 and "Traceback" in err


def test_formats_render(val_unseen, perfect_predictions):
    for fmt, marker in (("table", "SR ↑"), ("md", "| SR ↑ |"), ("csv", "metric,value,ci95_lo"), ("tex", r"\begin{tabular}")):
        code, out, err = run_cli("score", "--episodes", str(val_unseen[0]), "--gt", str(val_unseen[1]),
                                 "--predictions", str(perfect_predictions), "--format", fmt, "--bootstrap", "20")
        assert code == 0, err
        assert marker in out
    assert "100.00" in out  # rates in percent in the human formats


def test_score_does_not_import_heavy_libraries(val_unseen, perfect_predictions):
    code = (
        "import sys\nfrom evaltool.cli.main import main\n"
        f"rc = main(['score', '--episodes', {str(val_unseen[0])!r}, '--gt', {str(val_unseen[1])!r}, "
        f"'--predictions', {str(perfect_predictions)!r}, '--format', 'json', '--bootstrap', '10'])\n"
        "heavy = [m for m in ('torch', 'open3d', 'cv2', 'trimesh', 'scipy') if m in sys.modules]\n"
        "assert rc == 0 and not heavy, heavy\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "score" in capsys.readouterr().out


# --- what every output says: distance, DTW, SPL's d0, the Euclidean lower bound ---------------------

OUTPUT_FORMATS = ("table", "json", "csv", "md", "tex")


def _plain(text: str) -> str:
    """LaTeX's escapes undone, so one needle fits every format."""
    return text.replace("\\_", "_").replace("\\%", "%")


@pytest.mark.parametrize("fmt", OUTPUT_FORMATS)
def test_every_format_names_dtw_and_d0_and_the_euclidean_lower_bound(fmt, files, capsys):
    code, out, err = run_in_process(capsys, *files.score_args("--format", fmt))
    assert code == 0, err
    text = _plain(out)
    assert "fastdtw" in text and "info.geodesic_distance" in text
    assert "Euclidean distance to the goal is a lower bound of the geodesic one" in text
    assert "--distance graph:DIR" in text.replace("-{}-", "--") and "geodesic:SCENES_DIR" in text
    if fmt == "tex":  # visible where the table is typeset, not only in a comment
        assert r"\multicolumn{4}" in out and "lower bound" in out.split(r"\bottomrule")[1].split(r"\end{tabular}")[0]
    if fmt == "csv":  # on the rows of the metrics the distance decides, not on the others
        rows = {line.split(",")[0]: line for line in out.splitlines()[1:]}
        assert all("lower bound" in rows[m] for m in ("ne", "sr", "osr", "spl", "sdtw", "oracle_ne"))
        assert not any("lower bound" in rows[m] for m in ("ndtw", "cls", "pl", "steps"))


def test_every_per_episode_row_says_what_it_stands_on(files, tmp_path, capsys):
    rows = tmp_path / "rows.jsonl"
    code, _, err = run_in_process(capsys, *files.score_args("--per-episode", str(rows)))
    assert code == 0, err
    per = [json.loads(line) for line in rows.read_text().splitlines()]
    assert len(per) == 6
    for r in per:
        assert r["distance"] == "euclidean" and r["dtw"] == "fastdtw" and r["d0_source"] == "info.geodesic_distance"
        assert "lower bound of the geodesic one" in r["note"] and "graph:DIR" in r["note"]


@pytest.mark.parametrize("fmt", OUTPUT_FORMATS)
def test_graph_distances_carry_no_lower_bound_note(fmt, files, real, tmp_path, capsys):
    rows = tmp_path / "rows.jsonl"
    code, out, err = run_in_process(capsys, *files.score_args("--format", fmt, "--distance", f"graph:{real.graphs}",
                                                              "--per-episode", str(rows)))
    assert code == 0, err
    assert "lower bound" not in out and "fastdtw" in out
    assert all("note" not in json.loads(line) for line in rows.read_text().splitlines())


def test_exact_dtw_is_an_explicit_choice_named_everywhere(files, tmp_path, capsys):
    rows = tmp_path / "rows.jsonl"
    code, out, err = run_in_process(capsys, *files.score_args("--dtw", "exact", "--format", "json", "--per-episode", str(rows)))
    assert code == 0, err
    assert json.loads(out)["dtw"] == "exact"
    assert {json.loads(line)["dtw"] for line in rows.read_text().splitlines()} == {"exact"}
    code, out, _ = run_in_process(capsys, *files.score_args())
    assert code == 0 and "dtw fastdtw" in out.splitlines()[0]


def test_rates_are_written_as_the_docs_say(files, capsys):
    """json and csv carry fractions, table / md / tex percent, and docs/scoring.md says exactly that."""
    from pathlib import Path

    from evaltool.reports.score_format import RATE_SCALE

    docs = (Path(__file__).resolve().parents[2] / "docs" / "scoring.md").read_text()
    output = docs.split("## Output", 1)[1].split("\n## ", 1)[0]
    fraction_line = next(line for line in output.split(". ") if "fractions in [0, 1]" in line)
    percent_line = next(line for line in output.split(". ") if "in percent" in line)
    for fmt, scale in RATE_SCALE.items():
        code, out, err = run_in_process(capsys, *files.score_args("--format", fmt, "--bootstrap", "0"))
        assert code == 0, err
        osr = next(line for line in out.splitlines() if line.startswith(("OSR", "| OSR", "osr,", '    "osr"')))
        # the six episodes all pass within 3 m of the goal: OSR 100 % / 1.0
        assert ("100.00" in osr) == (scale == "percent"), (fmt, osr)
        assert f"`{fmt}`" in (percent_line if scale == "percent" else fraction_line), fmt
