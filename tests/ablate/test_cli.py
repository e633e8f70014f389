"""evaltool ablate: bad input is one line and exit status 2, before any run starts."""

from __future__ import annotations

import socket

import pytest

from evaltool.cli.main import main
from tests.ablate.conftest import TABLE, write_table


def _err(capsys, argv) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def _argv(two_bench, table, out, *extra):
    mdir, root = two_bench
    return ["ablate", str(table), "--out", str(out), "--manifest-dir", str(mdir), "--datasets-root", str(root),
            "--quiet", *extra]


def test_missing_table_file(capsys, tmp_path):
    assert "no such table file" in _err(capsys, ["ablate", str(tmp_path / "none.yaml")])


@pytest.mark.parametrize("row, expect", [
    ("{name: x, set: {segmenter: sam4}}", "policy_config.segmenter: unknown segmenter 'sam4'; valid names: box, oracle, sam3, vlm-coarse"),
    ("{name: x, set: {decision_maker: gpt}}", "unknown decision maker 'gpt'; valid names: language-rules, log-replay, oracle, "),
    ("{name: x, set: {candidate_sets: local}}", "unknown policy_config key 'candidate_sets'; valid keys:"),
    ("{name: x, set: {frame_memory: -1}}", "frame_memory = -1: expected a count >= 0"),
    ("{name: x, set: {depth_stride: 0}}", "depth_stride"),
    ("{name: x, set: {depth_stride: 2, map: {resolution: 0.1}}}", "depth_stride = 2 with a map: set map.depth_stride instead"),
    ("{name: x, set: {trigger_config: {period: 0}}}", "period"),
    ("{name: x, sets: {}}", "unknown key 'sets'"),
    ("{name: x, run: {policy: nope}}", "unknown policy 'nope'; valid names:"),
    ("{name: x, paper: {srr: 0.4}}", "unknown metric 'srr'"),
])
def test_bad_rows_name_the_file_and_the_valid_names(capsys, tmp_path, two_bench, row, expect):
    table = write_table(tmp_path / "t.yaml", TABLE + f"  - {row}\n")
    err = _err(capsys, _argv(two_bench, table, tmp_path / "out"))
    assert str(table) in err and expect in err
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_default_must_be_a_row(capsys, tmp_path, two_bench):
    table = write_table(tmp_path / "t.yaml", TABLE.replace("default: ref", "default: nothing"))
    assert "default 'nothing' is not a row" in _err(capsys, _argv(two_bench, table, tmp_path / "out"))


def test_missing_dataset_says_how_to_build_it(capsys, tmp_path, two_bench):
    mdir, _ = two_bench
    table = write_table(tmp_path / "t.yaml")
    err = _err(capsys, ["ablate", str(table), "--out", str(tmp_path / "o"), "--manifest-dir", str(mdir),
                        "--datasets-root", str(tmp_path / "empty"), "--no-build"])
    assert "is not built" in err and "evaltool datasets build --benchmark test-two --split val_unseen" in err


def test_a_ray_address_that_does_not_answer(capsys, tmp_path, two_bench):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # a port nobody listens on
    table = write_table(tmp_path / "t.yaml")
    err = _err(capsys, _argv(two_bench, table, tmp_path / "out", "--executor", "ray", "--address", f"127.0.0.1:{port}"))
    assert f"the Ray address 127.0.0.1:{port} does not answer" in err
    assert "address 'nohost'" in _err(capsys, _argv(two_bench, table, tmp_path / "out", "--executor", "ray", "--address", "nohost"))


@pytest.mark.parametrize("flag, expect", [(["--episodes", "0"], "expected a count >= 1 or 'all'"),
                                         (["--episodes", "some"], "expected a count >= 1 or 'all'"),
                                         (["--jobs", "0"], "jobs = 0"), (["--bootstrap", "0"], "n_boot = 0")])
def test_bad_numbers(capsys, tmp_path, flag, expect):
    table = write_table(tmp_path / "t.yaml")
    capsys.readouterr()
    try:
        rc = main(["ablate", str(table), "--out", str(tmp_path / "out"), *flag])
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    assert rc == 2 and expect in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_out_that_is_a_file(capsys, tmp_path, two_bench):
    table = write_table(tmp_path / "t.yaml")
    (tmp_path / "out").write_text("not a folder")
    assert "--out exists and is not a folder" in _err(capsys, _argv(two_bench, table, tmp_path / "out"))
    assert (tmp_path / "out").read_text() == "not a folder"


@pytest.mark.parametrize("var, value, expect", [
    ("EVALTOOL_CAST_THREADS", "many", "$EVALTOOL_CAST_THREADS = 'many': expected a thread count >= 0"),
    ("EVALTOOL_MALLOC_TUNING", "yes", "$EVALTOOL_MALLOC_TUNING = 'yes': expected 1"),
    ("EVALTOOL_FRAME_CACHE_MB", "-5", "$EVALTOOL_FRAME_CACHE_MB = '-5': expected a size in MiB >= 0"),
])
def test_a_bad_setting_in_the_environment(capsys, tmp_path, two_bench, monkeypatch, var, value, expect):
    monkeypatch.setenv(var, value)
    table = write_table(tmp_path / "t.yaml")
    assert expect in _err(capsys, _argv(two_bench, table, tmp_path / "out"))
    assert not (tmp_path / "out" / "runs").exists()
    mdir, root = two_bench
    assert expect in _err(capsys, ["run", "--benchmark", "test-two", "--manifests", str(mdir), "--datasets-root",
                                   str(root), "--out", str(tmp_path / "run"), "--quiet"])
    assert not (tmp_path / "run").exists()


# --- the packaged tables: by name, and listed ------------------------------------------------------

def test_list_names_every_packaged_table_with_its_title(capsys):
    from evaltool.ablate.suite import PACKAGED_TABLES

    capsys.readouterr()
    assert main(["ablate", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines]
    assert names == ["bev", "grounding", "instruction_memory", "main", "semantic", "trigger", "waypoints", "waypoints_oracle"]
    semantic = lines[names.index("semantic")]
    assert "Semantic strategy" in semantic and str(PACKAGED_TABLES / "semantic.yaml") in semantic
    assert "paper_waypoints" not in " ".join(names)  # a report reference, not a table


def test_a_packaged_name_resolves_to_its_file_and_a_path_stays_a_path(tmp_path):
    from evaltool.ablate.suite import PACKAGED_TABLES, load_tables, table_file

    assert table_file("semantic") == PACKAGED_TABLES / "semantic.yaml"
    assert [t.id for t in load_tables(["semantic", "main"])] == ["semantic", "main"]
    assert table_file("semantic.yaml") == type(PACKAGED_TABLES)("semantic.yaml")  # a file name is a file
    assert table_file(str(tmp_path / "x")) == tmp_path / "x"


@pytest.mark.bad_input("names", "ablate")
@pytest.mark.parametrize("argv, says", [
    (["ablate", "semantc"], "no packaged table named 'semantc' and no such file; packaged tables: bev, grounding,"),
    (["ablate", "paper_waypoints"], "no packaged table named 'paper_waypoints'"),
    (["ablate"], "give at least one table"),
    (["ablate", "--list", "main"], "--list takes no tables"),
    (["ablate", "semantic.yaml"], "no such table file"),
])
def test_table_names_that_are_not_tables(capsys, tmp_path, monkeypatch, argv, says):
    monkeypatch.chdir(tmp_path)
    assert says in _err(capsys, argv)
    assert not any(tmp_path.iterdir())


@pytest.mark.bad_input("inputs", "ablate")
@pytest.mark.parametrize("sets, expect", [
    (["decision_maker"], "--set 'decision_maker': expected KEY=VALUE"),
    (["=vlm"], "--set '=vlm': expected KEY=VALUE"),
    (["decision_maker..client=x"], "expected KEY=VALUE"),
    (["bev-view=global_north_up"], "expected KEY=VALUE"),
    (["bev_view=[global"], "--set bev_view: the value '[global' is not valid YAML"),
    (["decision_maker=vlmm"], "unknown decision maker 'vlmm'"),
    (["bev_views=global_north_up"], "unknown key 'policy_config.bev_views'"),
    (["frame_memory=-1"], "frame_memory = -1: expected a count >= 0"),
    (["frame_memory=many"], "frame_memory = 'many'"),
])
def test_bad_set_overrides_are_one_line_before_any_run(capsys, tmp_path, two_bench, sets, expect):
    table = write_table(tmp_path / "t.yaml")
    argv = _argv(two_bench, table, tmp_path / "out")
    for s in sets:
        argv += ["--set", s]
    err = _err(capsys, argv)
    assert expect in err, err
    assert not (tmp_path / "out").exists()  # refused before anything was written
