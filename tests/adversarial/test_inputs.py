"""Every YAML and JSON input through the one reader of each (``evaltool.io.yamlfiles``,
``evaltool.io.jsonfiles``), in every command: a key given twice is an error (never the last silently
kept), alias bombs are refused before they expand, YAML 1.1 booleans and nulls where text is meant
are read as written or refused with the fix, numbers are finite and in range, and an empty list
either means what it says or is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli

REPO = Path(__file__).resolve().parents[2]

#: nine levels of nine aliases: 9**7 (4.8 million) nodes once expanded, a few hundred bytes on disk
BOMB = "".join(
    f"{name}: &{name} [{', '.join([f'*{prev}'] * 9) if prev else ', '.join(['lol'] * 9)}]\n"
    for prev, name in zip(["", "l1", "l2", "l3", "l4", "l5", "l6"], ["l1", "l2", "l3", "l4", "l5", "l6", "l7"], strict=True)
)
RECURSIVE = "loop: &loop [*loop]\n"
ALIAS_REFUSED = "refused unexpanded"


# --- the YAML reader itself --------------------------------------------------------------------

YAML_VALUES = {
    # YAML 1.1 read these as booleans, octal, sexagesimal or dates; the reader keeps what was written
    "off-is-text": ("mode: off", "off"),
    "yes-is-text": ("mode: yes", "yes"),
    "no-is-text": ("name: no", "no"),
    "leading-zero-is-decimal": ("seed: 010", 10),
    "exponent-without-dot-is-a-number": ("sigma: 1e-3", 0.001),
    "time-is-text": ("at: 12:30", "12:30"),
    "date-is-text": ("day: 2024-01-01", "2024-01-01"),
    "octal-needs-0o": ("mode: 0o17", 15),
    "true-is-a-boolean": ("flag: true", True),
    "tilde-is-null": ("label: ~", None),
}


@pytest.mark.bad_input("inputs", "library")
@pytest.mark.parametrize("case", sorted(YAML_VALUES))
def test_yaml_values_are_read_as_written(case, tmp_path):
    from evaltool.io.yamlfiles import load_yaml

    text, expected = YAML_VALUES[case]
    p = tmp_path / "doc.yaml"
    p.write_text(text + "\n")
    (value,) = load_yaml(p).values()
    assert value == expected and type(value) is type(expected)


@pytest.mark.bad_input("inputs", "library")
def test_a_few_repeated_blocks_are_fine_but_a_bomb_is_refused_before_expanding(tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.io.yamlfiles import MAX_ALIAS_EXPANSION, load_yaml

    p = tmp_path / "doc.yaml"
    p.write_text("base: &base {depth_stride: 2, schedule: on-demand}\nrows: [*base, *base, {<<: *base, depth_stride: 1}]\n")
    doc = load_yaml(p)
    assert doc["rows"][2] == {"depth_stride": 1, "schedule": "on-demand"}
    p.write_text(BOMB)
    with pytest.raises(ConfigError, match=f"more than {MAX_ALIAS_EXPANSION:,}"):
        load_yaml(p)


# --- ablate: tables and their bases -------------------------------------------------------------

def _table(tmp_path: Path, edit=None, extra: str = "") -> Path:
    text = (REPO / "evaltool" / "ablate" / "tables" / "main.yaml").read_text()
    text = text.replace("base: bases/sparsenav.yaml", f"base: {REPO / 'evaltool' / 'ablate' / 'tables' / 'bases' / 'sparsenav.yaml'}")
    p = tmp_path / "table.yaml"
    p.write_text((edit(text) if edit else text) + extra)
    return p


TABLE_CASES = {
    "duplicate-top-level-key": (None, "table: other\n", "duplicate key 'table' at line 21", "first at line 3"),
    "duplicate-key-in-a-row": (lambda t: t.replace("  - name: reference policy\n", "  - name: reference policy\n    name: ref\n"), "",
                               "duplicate key 'name' at line 19"),
    "paper-value-in-percent": (lambda t: t.replace("sr: 0.428", "sr: 42.8"), "", "record sparsenav", "paper.sr = 42.8",
                               "a rate must be a fraction in [0, 1] (42.8 % is 0.428)"),
    "paper-value-nan": (lambda t: t.replace("spl: 0.352", "spl: .nan"), "", "paper.spl = nan: expected a finite number"),
    "paper-distance-negative": (lambda t: t.replace("ne: 5.96", "ne: -5.96"), "", "paper.ne = -5.96: expected a value >= 0"),
    "paper-rate-infinite": (lambda t: t.replace("ndtw: 0.486", "ndtw: .inf"), "", "paper.ndtw = inf"),
    "default-empty": (lambda t: t.replace("default: sparsenav", "default:"), "", "default: expected text, found null"),
    "row-name-empty": (lambda t: t.replace("  - name: reference policy", "  - name:"), "", "rows[2].name: expected text, found null"),
    "split-null": (lambda t: t.replace("split: val_unseen, metrics: [sr, spl, ne, osr]", "split: ~, metrics: [sr, spl, ne, osr]"), "",
                   "splits[0].split: expected text, found null"),
    "table-id-boolean": (lambda t: t.replace("table: main", "table: true"), "", "table: expected text, found the boolean true"),
    "notes-not-a-list": (None, "notes: one note\n", "notes: expected a list of text"),
    "rows-empty": (lambda t: t.split("rows:")[0] + "rows: []\n", "", "rows: expected a non-empty list"),
    "metrics-empty": (lambda t: t.replace("metrics: [sr, spl, ne, osr]", "metrics: []"), "", "splits[0].metrics: expected a non-empty list"),
    "alias-bomb": (None, BOMB, ALIAS_REFUSED),
    "recursive-alias": (None, RECURSIVE, "recursive alias at line 21"),
}


@pytest.mark.bad_input("inputs", "ablate")
@pytest.mark.parametrize("case", sorted(TABLE_CASES))
def test_ablation_table_is_refused_before_any_run(case, tmp_path, capsys):
    edit, extra, *needles = TABLE_CASES[case]
    table = _table(tmp_path, edit, extra)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "ablate", table, "--out", tmp_path / "out", "--no-build", "--episodes", "1", "--quiet")
    assert_error(code, err, table, *needles)
    assert out == ""
    guard.check()


@pytest.mark.bad_input("inputs", "ablate")
def test_ablation_base_run_config_with_a_duplicate_key(tmp_path, capsys):
    base = tmp_path / "base.yaml"
    base.write_text((REPO / "evaltool" / "ablate" / "tables" / "bases" / "sparsenav.yaml").read_text() + "policy: reference\n")
    table = _table(tmp_path, lambda t: t.replace(f"base: {REPO / 'evaltool' / 'ablate' / 'tables' / 'bases' / 'sparsenav.yaml'}", f"base: {base}"))
    code, _, err = run_cli(capsys, "ablate", table, "--out", tmp_path / "out", "--no-build", "--quiet")
    assert_error(code, err, base, "duplicate key 'policy'")


# --- run configs ------------------------------------------------------------------------------

RUN_CASES = {
    "duplicate-key": ("limit: 1\nlimit: 2\n", "duplicate key 'limit' at line 5 column 1 (first at line 4)"),
    "alias-bomb": (BOMB, ALIAS_REFUSED),
    "policy-null": ("policy: ~\n", "policy = None: expected text, found null"),
    "policy-config-yes": ("policy: sparsenav\npolicy_config: {progress_tracking: yes}\n",
                          "policy_config.progress_tracking = 'yes': expected bool: write true or false"),
    "episodes-empty-list": ("episodes: []\n", "episodes: an empty list selects no episode"),
    "split-off-is-a-split-name": ("split: off\n", "no split 'off'"),
    "seed-negative": ("seed: -3\n", "seed = -3: expected an integer >= 0"),
    "nested-too-deeply": ("policy_config: " + "[" * 2000 + "]" * 2000 + "\n", "nesting depth"),
}


@pytest.mark.bad_input("inputs", "run")
@pytest.mark.parametrize("case", sorted(RUN_CASES))
def test_run_config_is_refused_at_load(case, tmp_path, capsys):
    from tests.runs.bench import MANIFEST

    text, needle = RUN_CASES[case]
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "test-tiny.yaml").write_text(MANIFEST)
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"benchmark: test-tiny\nmanifest_dir: {tmp_path / 'm'}\ndatasets_root: {tmp_path / 'b'}\n{text}")
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "run", "--config", cfg, "--quiet", "--out", tmp_path / "run")
    assert_error(code, err, needle)
    assert out == ""
    guard.check()


@pytest.mark.bad_input("inputs", "run")
def test_run_episodes_flag_that_selects_nothing(tmp_path, capsys):
    cfg = tmp_path / "run.yaml"
    cfg.write_text("benchmark: test-tiny\n")
    code, _, err = run_cli(capsys, "run", "--config", cfg, "--episodes", ",", "--quiet", "--out", tmp_path / "run")
    assert_error(code, err, "--episodes: an empty list selects no episode")
    assert not (tmp_path / "run").exists()


# --- replay strategies, import profiles, dataset manifests, report references ------------------

STRATEGY_CASES = {
    "duplicate-key": ("label: a\nlabel: b\n", "duplicate key 'label'"),
    "alias-bomb": (BOMB, ALIAS_REFUSED),
    "label-null": ("label: ~\n", "label = None: expected text, found null"),
    "label-boolean": ("label: true\n", "quote it ('true')"),
}


@pytest.mark.bad_input("inputs", "replay")
@pytest.mark.parametrize("case", sorted(STRATEGY_CASES))
def test_replay_strategy_is_refused_before_any_log_is_read(case, tmp_path, capsys):
    text, needle = STRATEGY_CASES[case]
    strategy = tmp_path / "strategy.yaml"
    strategy.write_text(text)
    log = tmp_path / "episode.mcap"
    log.write_bytes(b"not read")
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "replay", "--strategy", strategy, log, "--out", tmp_path / "out")
    assert_error(code, err, strategy, needle)
    guard.check()


PROFILE_CASES = {
    "duplicate-key": ("pose_topic: /odom\npose_topic: /amcl_pose\n", "duplicate key 'pose_topic'"),
    "alias-bomb": (BOMB, ALIAS_REFUSED),
    "name-null": ("name: ~\n", "name = None: expected text, found null"),
}


@pytest.mark.bad_input("inputs", "import")
@pytest.mark.parametrize("case", sorted(PROFILE_CASES))
def test_import_profile_is_refused(case, shared_data, tmp_path, capsys):
    text, needle = PROFILE_CASES[case]
    profile = tmp_path / "robot.yaml"
    profile.write_text(text)
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "import", shared_data / "logs" / "nav2_turtlebot.mcap", "--profile", profile,
                           "--instruction", "go", "-o", tmp_path / "episode.mcap")
    assert_error(code, err, profile, needle)
    guard.check()


MANIFEST_CASES = {
    "duplicate-key": (lambda t: t + "name: other\n", "duplicate key 'name'"),
    "alias-bomb": (lambda t: t + BOMB, ALIAS_REFUSED),
    "duplicate-split": (lambda t: t + "  val_unseen:\n    seeds: [1]\n", "duplicate key 'val_unseen'"),
}


@pytest.mark.bad_input("inputs", "datasets")
@pytest.mark.parametrize("case", sorted(MANIFEST_CASES))
def test_dataset_manifest_is_refused(case, tmp_path, capsys):
    from tests.runs.bench import MANIFEST

    edit, needle = MANIFEST_CASES[case]
    mdir = tmp_path / "manifests"
    mdir.mkdir()
    (mdir / "test-tiny.yaml").write_text(edit(MANIFEST))
    guard = Unchanged(tmp_path)
    code, _, err = run_cli(capsys, "datasets", "--manifests", mdir, "build", "--out", tmp_path / "build")
    assert_error(code, err, mdir / "test-tiny.yaml", needle)
    guard.check()


REPORT_CASES = {
    "summary-duplicate-metric": ("summary.json", lambda t: t.replace('"metrics": {', '"metrics": {"sr": 1.0, ', 1), "duplicate key 'sr'"),
    "manifest-duplicate-key": ("manifest.json", lambda t: t[:-1] + ', "kind": "other"}', "duplicate key 'kind'"),
    "summary-not-utf8": ("summary.json", lambda t: "\udcff", "not UTF-8 text"),
}


@pytest.mark.bad_input("inputs", "report")
@pytest.mark.parametrize("case", sorted(REPORT_CASES))
def test_report_run_folder_json_is_checked(case, run_folder, capsys):
    name, edit, needle = REPORT_CASES[case]
    path = run_folder / name
    text = edit(path.read_text())
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    code, out, err = run_cli(capsys, "report", run_folder)
    assert_error(code, err, path, needle)
    assert out == ""


@pytest.mark.bad_input("inputs", "report")
def test_report_reference_with_a_duplicate_row(run_folder, tmp_path, capsys):
    ref = tmp_path / "paper.yaml"
    ref.write_text("source: the paper\nrows:\n  agent: {sr: 0.4}\n  agent: {sr: 0.5}\n")
    code, _, err = run_cli(capsys, "report", run_folder, "--reference", ref)
    assert_error(code, err, ref, "duplicate key 'agent' at line 4")


@pytest.mark.bad_input("inputs", "regress")
def test_regress_baseline_with_a_duplicate_key(run_folder, tmp_path, capsys):
    baseline = tmp_path / "baseline.json"
    baseline.write_text('{"kind": "evaltool.baseline", "runs": {}, "runs": {}}')
    code, _, err = run_cli(capsys, "regress", "--baseline", baseline, run_folder)
    assert_error(code, err, baseline, "duplicate key 'runs'")


# --- score: episode, gt and prediction JSON ----------------------------------------------------

def _first_record(preds: dict) -> str:
    return json.dumps(next(iter(preds.values()))[0])


SCORE_CASES = {
    "prediction-record-duplicate-stop": ("predictions", lambda t, p: t.replace(_first_record(p), _first_record(p)[:-1] + ', "stop": true}', 1),
                                         "duplicate key 'stop' in the object at line 1"),
    "episode-duplicate-field": ("episodes", lambda t, p: t.replace('"episode_id"', '"scene_id": "x", "episode_id"', 1),
                                "duplicate key 'scene_id'"),
    "gt-entry-duplicate-field": ("gt", lambda t, p: t.replace('"locations"', '"actions": [], "locations"', 1), "duplicate key 'actions'"),
    "number-beyond-the-digit-limit": ("predictions", lambda t, p: t.replace('"heading": 0.0', '"heading": ' + "9" * 5000, 1),
                                      "a number too long to read"),
    "nested-too-deeply": ("predictions", lambda t, p: "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "heading-overflows-to-infinity": ("predictions", lambda t, p: t.replace('"heading": 0.0', '"heading": 1e400', 1), "is not finite"),
}


@pytest.mark.bad_input("inputs", "score")
@pytest.mark.parametrize("case", sorted(SCORE_CASES))
def test_score_json_inputs(case, files, tmp_path, capsys):
    which, edit, needle = SCORE_CASES[case]
    path = getattr(files, which)
    path.write_text(edit(path.read_text(), json.loads(files.predictions.read_text())))
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, *files.score_args())
    assert_error(code, err, path, needle)
    assert out == ""
    guard.check()


@pytest.mark.bad_input("inputs", "score")
def test_score_predictions_with_a_byte_order_mark_score_exactly(files, capsys):
    code, plain, err = run_cli(capsys, *files.score_args("--format", "json"))
    assert code == 0, err
    files.predictions.write_text("\ufeff" + files.predictions.read_text())
    code, marked, err = run_cli(capsys, *files.score_args("--format", "json"))
    assert code == 0, err
    assert json.loads(marked)["metrics"] == json.loads(plain)["metrics"]
