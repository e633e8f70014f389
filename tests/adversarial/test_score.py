"""``evaltool score`` under hostile inputs: options, episode / gt / prediction files, outputs."""

from __future__ import annotations

import gzip
import json

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli, write_files

# --- options: validated before any file is read ------------------------------------------------

BAD_OPTIONS = {
    "success-distance-negative": (["--success-distance", "-1"], "--success-distance = -1.0"),
    "success-distance-zero": (["--success-distance", "0"], "--success-distance = 0.0"),
    "success-distance-nan": (["--success-distance", "nan"], "--success-distance = nan"),
    "success-distance-inf": (["--success-distance", "inf"], "--success-distance = inf"),
    "bootstrap-negative": (["--bootstrap", "-5"], "--bootstrap = -5"),
    "bootstrap-absurd": (["--bootstrap", str(10**12)], "--bootstrap = 1000000000000"),
    "seed-negative": (["--seed", "-1"], "--seed = -1"),
    "distance-unknown-lists-all": (["--distance", "geodesc:/x"], "valid: euclidean, graph:DIR, geodesic:SCENES_DIR"),
    "distance-euclidean-argument": (["--distance", "euclidean:3"], "takes no argument"),
    "distance-graph-missing-dir": (["--distance", "graph:/no/such/graphs"], "graph directory not found"),
}


@pytest.mark.parametrize("case", sorted(BAD_OPTIONS))
def test_bad_option_is_refused_before_work(case, files, tmp_path, capsys):
    extra, needle = BAD_OPTIONS[case]
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *files.score_args(*extra))
    assert_error(code, err, needle)
    assert out == ""
    guard.check()


def test_run_dir_and_files_together_are_refused(files, tmp_path, capsys):
    code, _, err = run_cli(capsys, "score", str(tmp_path), "--episodes", str(files.episodes), "--predictions", str(files.predictions))
    assert_error(code, err, "not both")


def test_missing_gt_is_refused(files, capsys):
    code, _, err = run_cli(capsys, "score", "--episodes", str(files.episodes), "--predictions", str(files.predictions))
    assert_error(code, err, "--gt is required")


# --- malformed episode files: blamed on the episode file, naming the episode -------------------

def _ep(mutate):
    def apply(eps, gt, preds):
        mutate(eps["episodes"][2])
    return apply


EPISODE_CASES = {
    "start-position-moved-blames-episodes-file": (_ep(lambda e: e["start_position"].__setitem__(0, e["start_position"][0] + 2.0)),
                                                  "episode 3", "bad start_position in the episode file"),
    "start-position-boolean": (_ep(lambda e: e["start_position"].__setitem__(1, True)), "episode 3", "found a boolean"),
    "start-position-huge": (_ep(lambda e: e["start_position"].__setitem__(0, 1e300)), "episode 3", "beyond"),
    "goal-radius-text": (_ep(lambda e: e["goals"][0].__setitem__("radius", "3m")), "episode 3", "goals[0].radius"),
    "goal-position-two-numbers": (_ep(lambda e: e["goals"][0].__setitem__("position", [1.0, 2.0])), "episode 3", "goals[0].position"),
    "goals-empty": (_ep(lambda e: e.__setitem__("goals", [])), "episode 3", "'goals' is empty"),
    "rotation-not-unit": (_ep(lambda e: e.__setitem__("start_rotation", [0, 0, 0, 2])), "episode 3", "quaternion norm"),
    "episode-id-boolean": (_ep(lambda e: e.__setitem__("episode_id", True)), "episodes[2]", "'episode_id' must be"),
    "episode-id-null": (_ep(lambda e: e.__setitem__("episode_id", None)), "episodes[2]", "'episode_id' must be"),
    "instruction-not-text": (_ep(lambda e: e.__setitem__("instruction", {"instruction_text": 5})), "episode 3", "instruction_text"),
    "reference-path-nan": (_ep(lambda e: e["reference_path"][1].__setitem__(2, float("nan"))), "episode 3", "non-finite"),
    "landmarks-not-list": (_ep(lambda e: e.__setitem__("landmarks", "chair")), "episode 3", "'landmarks': expected a list"),
    "duplicate-episode-id": (lambda eps, gt, preds: eps["episodes"][3].__setitem__("episode_id", 3), "episode 3", "duplicate episode id"),
    "episodes-not-a-list": (lambda eps, gt, preds: eps.__setitem__("episodes", {"1": 2}), "not a VLN-CE episode file"),
}


@pytest.mark.parametrize("case", sorted(EPISODE_CASES))
def test_malformed_episode_file(case, real, tmp_path, capsys):
    mutate, *needles = EPISODE_CASES[case]
    eps, gt, preds = real.copy()
    mutate(eps, gt, preds)
    f = write_files(tmp_path / "in", eps, gt, preds)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *f.score_args())
    line = assert_error(code, err, f.episodes, *needles)
    assert str(f.gt) not in line  # never blamed on the gt file
    guard.check()


# --- malformed gt files -------------------------------------------------------------------------

GT_CASES = {
    "locations-boolean": (lambda gt: gt["2"]["locations"][1].__setitem__(0, False), "episode 2", "boolean"),
    "locations-not-points": (lambda gt: gt["2"].__setitem__("locations", [[1, 2]]), "episode 2", "expected shape (N, 3)"),
    "forward-steps-text": (lambda gt: gt["2"].__setitem__("forward_steps", "ten"), "episode 2", "forward_steps: expected an integer"),
    "forward-steps-mismatch": (lambda gt: gt["2"].__setitem__("forward_steps", 1), "episode 2", "forward_steps=1"),
    "entry-not-object": (lambda gt: gt.__setitem__("2", [1, 2, 3]), "episode 2", "expected an object"),
    "entry-missing-locations": (lambda gt: gt["2"].pop("locations"), "episode 2", "missing field 'locations'"),
    "missing-entry": (lambda gt: gt.pop("4"), "no gt entry for 1 of 6 episodes (4)"),
    "start-moved": (lambda gt: gt["5"]["locations"][0].__setitem__(0, gt["5"]["locations"][0][0] + 1.0), "episode 5",
                    "gt file from another split"),
}


@pytest.mark.parametrize("case", sorted(GT_CASES))
def test_malformed_gt_file(case, real, tmp_path, capsys):
    mutate, *needles = GT_CASES[case]
    eps, gt, preds = real.copy()
    mutate(gt)
    f = write_files(tmp_path / "in", eps, gt, preds)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.gt, *needles)
    guard.check()


def test_duplicate_key_in_gt_is_refused_not_last_wins(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    body = json.dumps(gt)
    twin = json.dumps({"3": gt["3"]})[1:-1]  # a second, different entry for episode 3 at the end
    f = write_files(tmp_path / "in", eps, body[:-1] + ", " + twin.replace('"3"', '"3"', 1) + "}", preds)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.gt, "duplicate key '3'")


def test_truncated_gzip_gt(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    f = write_files(tmp_path / "in", eps, gt, preds)
    gz = tmp_path / "in" / "val_unseen_gt.json.gz"
    data = gzip.compress(f.gt.read_bytes())
    gz.write_bytes(data[: len(data) // 2])
    code, _, err = run_cli(capsys, "score", "--episodes", f.episodes, "--gt", gz, "--predictions", f.predictions)
    assert_error(code, err, gz, "truncated gzip")


def test_truncated_episode_file(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    text = json.dumps(eps)
    f = write_files(tmp_path / "in", text[: len(text) // 3], gt, preds)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.episodes, "invalid JSON", "truncated file")


def test_binary_episode_file(real, tmp_path, capsys):
    f = write_files(tmp_path / "in", *real.copy())
    f.episodes.write_bytes(b"\xff\xfe\x00garbage")
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.episodes, "not UTF-8")


def test_episode_file_is_a_folder(files, tmp_path, capsys):
    code, _, err = run_cli(capsys, "score", "--episodes", tmp_path, "--gt", files.gt, "--predictions", files.predictions)
    assert_error(code, err, tmp_path, "is a directory")


# --- malformed predictions ----------------------------------------------------------------------

PRED_CASES = {
    "position-boolean": (lambda p: p["1"][3].__setitem__("position", [True, 0.1, 2.0]), "episode 1", "boolean"),
    "final-record-without-stop": (lambda p: [r.pop("stop") for r in p["2"]], "episode 2", "has no 'stop'"),
    "stop-text": (lambda p: p["2"][-1].__setitem__("stop", "yes"), "episode 2", "'stop' must be true or false"),
    "stop-mid-path": (lambda p: p["3"][1].__setitem__("stop", True), "episode 3", "only the final record may stop"),
    "heading-boolean": (lambda p: p["4"][0].__setitem__("heading", False), "episode 4", "'heading' must be a number"),
    "heading-nan": (lambda p: p["4"][0].__setitem__("heading", float("nan")), "episode 4", "heading[0] is not finite"),
    "position-nan": (lambda p: p["5"][2]["position"].__setitem__(1, float("nan")), "episode 5", "non-finite"),
    "position-infinity": (lambda p: p["5"][2]["position"].__setitem__(1, float("inf")), "episode 5", "non-finite"),
    "position-huge": (lambda p: p["6"][-1]["position"].__setitem__(0, 1e200), "episode 6", "beyond"),
    "empty-trajectory": (lambda p: p.__setitem__("2", []), "episode 2", "empty trajectory"),
    "record-without-position": (lambda p: p["2"][1].pop("position"), "episode 2", "step 1"),
    "records-not-a-list": (lambda p: p.__setitem__("2", {"position": [0, 0, 0]}), "episode 2", "expected a list"),
}


@pytest.mark.parametrize("case", sorted(PRED_CASES))
def test_malformed_predictions(case, real, tmp_path, capsys):
    mutate, *needles = PRED_CASES[case]
    eps, gt, preds = real.copy()
    mutate(preds)
    f = write_files(tmp_path / "in", eps, gt, preds)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.predictions, *needles)
    guard.check()


MATCH_CASES = {
    "unknown-episode": (lambda p: p.__setitem__("999", p["1"]), "predictions for 1 unknown episode_ids: 999"),
    "missing-episode": (lambda p: p.pop("6"), "no prediction for 1 of 6 episodes", "--subset"),
    "start-far-away": (lambda p: p.__setitem__("2", p["4"]), "episode 2", "from the episode's start position"),
    "empty-file": (lambda p: p.clear(), "holds no predictions"),
}


@pytest.mark.parametrize("case", sorted(MATCH_CASES))
def test_predictions_that_do_not_match_the_episodes(case, real, tmp_path, capsys):
    mutate, *needles = MATCH_CASES[case]
    eps, gt, preds = real.copy()
    mutate(preds)
    f = write_files(tmp_path / "in", eps, gt, preds)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, *needles)


def test_duplicate_key_in_predictions(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    text = json.dumps(preds)
    f = write_files(tmp_path / "in", eps, gt, text[:-1] + ", " + json.dumps({"1": preds["1"]})[1:])
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.predictions, "duplicate key '1'")


def test_same_episode_in_two_prediction_files(files, tmp_path, capsys):
    second = tmp_path / "more.json"
    second.write_text(json.dumps({"2": json.loads(files.predictions.read_text())["2"]}))
    code, _, err = run_cli(capsys, *files.score_args("--predictions", str(second)))
    assert_error(code, err, second, "episode 2", "also in")


def test_rxr_lines_do_not_merge_with_leaderboard(files, tmp_path, capsys):
    rxr = tmp_path / "rxr.jsonl"
    rxr.write_text(json.dumps({"instruction_id": 1, "path": [[0, 0, 0]]}) + "\n")
    code, _, err = run_cli(capsys, *files.score_args("--predictions", str(rxr)))
    assert_error(code, err, rxr, "cannot merge")


def test_rxr_duplicate_instruction_id(files, tmp_path, capsys):
    rxr = tmp_path / "rxr.jsonl"
    line = json.dumps({"instruction_id": 7, "path": [[0, 0, 0], [1, 0, 0]]})
    rxr.write_text(line + "\n" + line + "\n")
    code, _, err = run_cli(capsys, "score", "--episodes", files.episodes, "--gt", files.gt, "--predictions", rxr)
    assert_error(code, err, rxr, "line 2", "duplicate instruction_id '7'")


# --- the output path: never an input, never someone else's file ----------------------------------

@pytest.mark.parametrize("which", ["predictions", "gt", "episodes"])
def test_per_episode_output_that_names_an_input_is_refused(which, files, tmp_path, capsys):
    target = getattr(files, which)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *files.score_args("--per-episode", str(target), "--overwrite"))
    assert_error(code, err, target, "also an input")
    assert out == ""
    guard.check()


def test_per_episode_output_that_is_a_folder(files, tmp_path, capsys):
    (tmp_path / "rows").mkdir()
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", str(tmp_path / "rows")))
    assert_error(code, err, tmp_path / "rows", "existing folder")
    guard.check()


def test_per_episode_output_below_a_file(files, tmp_path, capsys):
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", str(files.gt / "rows.jsonl")))
    assert_error(code, err, "is a file, not a folder")


def test_per_episode_output_over_an_unrelated_file_needs_overwrite(files, tmp_path, capsys):
    notes = tmp_path / "notes.jsonl"
    notes.write_text('{"my": "notes, not metrics"}\n')
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, *files.score_args("--per-episode", str(notes)))
    assert_error(code, err, notes, "--overwrite")
    guard.check()
    code, _, _ = run_cli(capsys, *files.score_args("--per-episode", str(notes), "--overwrite"))
    assert code == 0 and len(notes.read_text().splitlines()) == 6
    guard.check(notes)


def test_per_episode_output_we_wrote_is_replaced(files, tmp_path, capsys):
    rows = tmp_path / "rows.jsonl"
    assert run_cli(capsys, *files.score_args("--per-episode", str(rows)))[0] == 0
    first = rows.read_text()
    assert run_cli(capsys, *files.score_args("--per-episode", str(rows)))[0] == 0
    assert rows.read_text() == first and [json.loads(x)["episode_id"] for x in first.splitlines()] == list("123456")


@pytest.mark.parametrize(("flag", "first"), [("--gt", "--episodes"), ("--predictions", "--predictions")])
def test_the_same_file_given_for_two_inputs(flag, first, files, capsys):
    if flag == "--gt":
        argv = ["score", "--episodes", files.episodes, "--gt", files.episodes, "--predictions", files.predictions]
    else:
        argv = [*files.score_args(), "--predictions", str(files.predictions)]
    code, _, err = run_cli(capsys, *argv)
    assert_error(code, err, f"{flag} names the same file as {first}")


# --- scoring definitions: SPL's d0, DTW and distance names ---------------------------------------

def _independent_spl(eps, gt, preds, d0_of):
    """habitat-lab's SPL per episode from the raw records: success * d0 / max(d0, PL)."""
    import math

    out = {}
    for e in eps["episodes"]:
        path = [r["position"] for r in preds[str(e["episode_id"])]]
        length = sum(math.dist(a, b) for a, b in zip(path, path[1:], strict=False))
        success = math.dist(path[-1], e["goals"][0]["position"]) < 3.0
        d0 = d0_of(e)
        out[str(e["episode_id"])] = success * d0 / max(d0, length)
    return out


def _scored_without_geodesic(real, tmp_path, capsys, which: slice):
    """The six episodes with ``info.geodesic_distance`` removed from ``episodes[which]``, scored to json
    and per-episode rows: (files, raw inputs, result, rows by episode id)."""
    eps, gt, preds = real.copy()
    for e in eps["episodes"][which]:
        del e["info"]["geodesic_distance"]
    f = write_files(tmp_path / "in", eps, gt, preds)
    rows = tmp_path / "rows.jsonl"
    code, out, err = run_cli(capsys, *f.score_args("--format", "json", "--per-episode", str(rows)))
    assert code == 0, err
    per = {r["episode_id"]: r for r in map(json.loads, rows.read_text().splitlines())}
    return f, (eps, gt, preds), json.loads(out), per


def _straight_line(e):
    import math

    return math.dist(e["start_position"], e["goals"][0]["position"])


@pytest.mark.bad_input("scoring", "score")
def test_episodes_without_geodesic_distance_fall_back_with_a_note(real, tmp_path, capsys):
    f, raw, result, per = _scored_without_geodesic(real, tmp_path, capsys, slice(None))
    assert result["d0"] == "euclidean"
    assert any(n.startswith("SPL d0: no episode has info.geodesic_distance; d0 is the euclidean") for n in result["notes"])
    expected = _independent_spl(*raw, _straight_line)
    assert result["metrics"]["spl"] == pytest.approx(sum(expected.values()) / len(expected), rel=1e-12)
    assert {r["d0_source"] for r in per.values()} == {"euclidean"}
    code, out, _ = run_cli(capsys, *f.score_args())
    assert code == 0 and "note: SPL d0: no episode has info.geodesic_distance" in out and "SPL d0 euclidean" in out


@pytest.mark.bad_input("scoring", "score")
def test_some_episodes_without_geodesic_distance_are_named_and_marked_per_episode(real, tmp_path, capsys):
    _, raw, result, per = _scored_without_geodesic(real, tmp_path, capsys, slice(1, 3))
    assert result["d0"] == "info.geodesic_distance+euclidean"
    assert "SPL d0: 2 of 6 episodes have no info.geodesic_distance (2, 3)" in " ".join(result["notes"])
    assert [per[k]["d0_source"] for k in "123456"] == ["info.geodesic_distance", "euclidean", "euclidean",
                                                       "info.geodesic_distance", "info.geodesic_distance",
                                                       "info.geodesic_distance"]
    expected = _independent_spl(*raw, lambda e: e["info"].get("geodesic_distance") or _straight_line(e))
    assert all(per[k]["spl"] == pytest.approx(v, rel=1e-12) for k, v in expected.items())


GEODESIC_CASES = {
    "text": "7.9 m",
    "boolean": True,
    "negative": -2.5,
    "nan": float("nan"),
    "list": [7.9],
}


@pytest.mark.bad_input("scoring", "score")
@pytest.mark.parametrize("case", sorted(GEODESIC_CASES))
def test_bad_geodesic_distance_is_one_line(case, real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    eps["episodes"][2]["info"]["geodesic_distance"] = GEODESIC_CASES[case]
    f = write_files(tmp_path / "in", eps, gt, preds)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.episodes, "episode 3", "info.geodesic_distance: expected a finite number >= 0 (m)")
    assert out == ""
    guard.check()


@pytest.mark.bad_input("scoring", "score")
def test_info_that_is_not_an_object_is_one_line(real, tmp_path, capsys):
    eps, gt, preds = real.copy()
    eps["episodes"][2]["info"] = [7.9]
    f = write_files(tmp_path / "in", eps, gt, preds)
    code, _, err = run_cli(capsys, *f.score_args())
    assert_error(code, err, f.episodes, "episode 3", "field 'info': expected an object, found list")


NAME_CASES = {
    "dtw-misspelt": (["--dtw", "fastdwt"], "--dtw 'fastdwt': unknown DTW; valid: fastdtw, exact"),
    "dtw-capitals": (["--dtw", "Exact"], "valid: fastdtw, exact"),
    "dtw-empty": (["--dtw", ""], "valid: fastdtw, exact"),
    "distance-misspelt": (["--distance", "euclidian"], "unknown distance 'euclidian'; valid: euclidean, graph:DIR, geodesic:SCENES_DIR"),
    "distance-plural": (["--distance", "graphs:/data/graphs"], "valid: euclidean, graph:DIR, geodesic:SCENES_DIR"),
}


@pytest.mark.bad_input("scoring", "score")
@pytest.mark.parametrize("case", sorted(NAME_CASES))
def test_unknown_dtw_or_distance_name_lists_the_valid_ones_before_any_file_is_read(case, tmp_path, capsys):
    extra, needle = NAME_CASES[case]
    guard = Unchanged(tmp_path)
    missing = tmp_path / "no-such-episodes.json"  # never opened: the name is refused first
    code, out, err = run_cli(capsys, "score", "--episodes", str(missing), "--gt", str(missing), "--predictions",
                             str(tmp_path / "no-such-predictions.json"), *extra)
    line = assert_error(code, err, needle)
    assert "no-such" not in line and out == ""
    guard.check()
