"""The ablation runner: dedupe, MISSING rows, resume after kill -9, --jobs 1 == --jobs 2, local Ray."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from evaltool.ablate.runner import AblateOptions, run_ablations
from tests.ablate.conftest import write_table


def _options(two_bench, out, **kw) -> AblateOptions:
    mdir, root = two_bench
    kw.setdefault("jobs", 1)
    kw.setdefault("episodes", None)
    return AblateOptions(out=str(out), manifest_dir=str(mdir), datasets_root=str(root), progress=False, n_boot=200, **kw)


def _rows(run_dir: Path) -> dict[str, dict]:
    rows = [json.loads(x) for x in (run_dir / "per_episode.jsonl").read_text().splitlines()]
    for r in rows:
        r.pop("seconds")
    return {r["episode_id"]: r for r in rows}


def _all_rows(result) -> dict[str, dict]:
    return {st.key: _rows(st.out) for st in result.runs.values()}


@pytest.fixture(scope="module")
def uninterrupted(two_bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("abl") / "one"
    table = write_table(out.parent / "tiny.yaml")
    return table, run_ablations([table], _options(two_bench, out))


def test_rows_dedupe(uninterrupted):
    _, res = uninterrupted
    assert len(res.runs) == 2  # local + ref; "ref again" is the same config and runs once
    ref = next(st for st in res.runs.values() if st.spec.config.policy == "reference")
    assert sorted(ref.labels) == ["tiny/ref", "tiny/ref again"]
    manifest = json.loads((ref.out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["config_hash"] == ref.key
    assert sorted(manifest["files"]) == ["manifest.json", "per_episode.jsonl", "predictions.json", "summary.json",
                                         "trajectories.jsonl"]
    assert [r["episode_id"] for r in _rows(ref.out).values()] == ["1", "2", "3", "4", "5", "6"]


def test_a_row_whose_component_cannot_be_built_here_is_missing(uninterrupted, two_bench, monkeypatch):
    """A registered component that cannot be built here (here a decision maker needing an extra that is
    not installed) is a MISSING row with the reason, in the results and the Markdown; the runnable rows
    resume untouched. A name no registry holds is a typo instead (tests/ablate/test_cli.py)."""
    from evaltool.agent.decision import DECISION_MAKERS, DecisionMaker
    from evaltool.errors import MissingExtraError

    @dataclasses.dataclass(frozen=True)
    class NeedsExtraConfig:
        def __post_init__(self):  # as a config checking its model files with the extra's loader
            raise MissingExtraError("decision maker 'needs-extra' needs the extra 'gpu' (pip install evaltool[gpu])")

    class NeedsExtra(DecisionMaker):
        name = "needs-extra"
        Config = NeedsExtraConfig

        def decide(self, ctx):
            raise AssertionError("never built")

    table, res = uninterrupted
    monkeypatch.setitem(DECISION_MAKERS._items, "needs-extra", NeedsExtra)
    with_lr = write_table(table.parent / "tiny-lr.yaml", table.read_text() + "  - {name: lr, set: {decision_maker: needs-extra}}\n")
    again = run_ablations([with_lr], _options(two_bench, res.out))
    assert again.episodes_run == 0 and again.episodes_resumed == 12
    missing = {c.row: c.reason for c in again.cells["tiny"] if hasattr(c, "reason")}
    assert list(missing) == ["lr"] and "needs the extra 'gpu'" in missing["lr"]
    md = (again.out / "tables" / "tiny.md").read_text()
    assert "| lr | MISSING |" in md and "needs-extra" in md


def test_rerun_skips_finished_episodes(uninterrupted, two_bench):
    table, res = uninterrupted
    again = run_ablations([table], _options(two_bench, res.out))
    assert again.episodes_run == 0 and again.episodes_resumed == 12
    assert _all_rows(again) == _all_rows(res)


@pytest.mark.slow
def test_jobs_2_gives_the_same_rows(uninterrupted, two_bench, tmp_path):
    table, res = uninterrupted
    two = run_ablations([table], _options(two_bench, tmp_path / "two", jobs=2))
    assert two.episodes_run == 12
    assert _all_rows(two) == _all_rows(res)
    for st in two.runs.values():
        ref = res.runs[st.key].out
        assert (st.out / "predictions.json").read_bytes() == (ref / "predictions.json").read_bytes()


@pytest.mark.slow
def test_resume_after_kill_equals_uninterrupted(uninterrupted, two_bench, tmp_path):
    table, res = uninterrupted
    mdir, root = two_bench
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "evaltool", "ablate", str(table), "--episodes", "all", "--jobs", "1", "--quiet",
           "--out", str(out), "--manifest-dir", str(mdir), "--datasets-root", str(root), "--bootstrap", "200"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    local = next(st for st in res.runs.values() if st.spec.config.policy != "reference")
    rows_file = out / "runs" / local.out.parent.name / local.out.name / "per_episode.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if rows_file.is_file() and len(rows_file.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    manifest = json.loads((rows_file.parent / "manifest.json").read_text())
    assert manifest["status"] == "running"  # killed: nothing could mark it
    resumed = run_ablations([table], _options(two_bench, out))
    assert resumed.episodes_resumed >= 2 and resumed.episodes_run < 12
    assert _all_rows(resumed) == _all_rows(res)
    for st in resumed.runs.values():
        ref = res.runs[st.key].out
        for name in ("predictions.json", "trajectories.jsonl"):
            assert (st.out / name).read_bytes() == (ref / name).read_bytes(), name
        a, b = (json.loads((d / "summary.json").read_text()) for d in (st.out, ref))
        assert a["metrics"] == b["metrics"]


@pytest.mark.slow
def test_local_ray_gives_the_same_rows(uninterrupted, two_bench, tmp_path):
    pytest.importorskip("ray")
    table, res = uninterrupted
    text = table.read_text().replace("  - {name: local, set: {candidate_set: local}, run: {max_steps: 60}, paper: {sr: 0.291}}\n", "")
    only_ref = write_table(tmp_path / "ref.yaml", text.replace("default: ref", "default: ref"))
    ray_res = run_ablations([only_ref], _options(two_bench, tmp_path / "ray", jobs=2, executor="ray"))
    (st,) = ray_res.runs.values()
    assert _rows(st.out) == _rows(res.runs[st.key].out)


def test_another_config_in_the_folder_is_refused_unless_forced(uninterrupted, two_bench, tmp_path):
    from evaltool.errors import ConfigError
    from evaltool.runs.folder import RunFolder

    _, res = uninterrupted
    st = next(iter(res.runs.values()))
    with pytest.raises(ConfigError, match="another config"):
        RunFolder.open(st.out, config_hash="0" * 64)
    assert (st.out / "per_episode.jsonl").read_text()  # nothing lost


def test_example_bevs_of_a_row(uninterrupted, tmp_path):
    import cv2

    from evaltool.ablate.examples import example_bevs

    _, res = uninterrupted
    local = next(st for st in res.runs.values() if st.spec.config.policy != "reference")
    ref = next(st for st in res.runs.values() if st.spec.config.policy == "reference")
    png = example_bevs(local, tmp_path / "local.png")
    img = cv2.imread(str(png))
    assert img.shape[0] == 512 and img.shape[1] >= 512 and img.std() > 0  # a strip of 512 x 512 BEVs
    assert example_bevs(ref, tmp_path / "ref.png") is None  # the reference policy shows no BEV


NOISY_TABLE = """\
table: noisy
title: Noisy depth
base: {policy: sparsenav, policy_config: {decision_maker: oracle, semantic_scope: none}}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr]}]
default: noisy
rows:
  - {name: noisy, run: {max_steps: 60, depth_noise: {sigma_base: 0.05, dropout: 0.2}}}
"""


def test_an_example_reruns_the_tables_episode_as_the_run_drove_it(uninterrupted, two_bench, tmp_path):
    # the same simulator settings (sparse frames, depth noise) and seed: the same trajectory, record for record
    from evaltool.ablate.examples import rerun_first_episode

    _, res = uninterrupted
    noisy = run_ablations([write_table(tmp_path / "noisy.yaml", NOISY_TABLE)],
                          _options(two_bench, tmp_path / "out", episodes=2, reports=False))
    (st_noisy,) = noisy.runs.values()
    assert st_noisy.spec.config.depth_noise is not None
    for st in [*res.runs.values(), st_noisy]:
        ep, env, _ = rerun_first_episode(st)
        assert env.frames.sparse or st.spec.config.policy == "reference"
        saved = json.loads((st.out / "predictions.json").read_text())[ep.episode_id]
        traj = env.trajectory()
        assert len(saved) == len(traj.positions)
        np.testing.assert_array_equal(np.array([r["position"] for r in saved]), traj.positions)


BEV_TABLE = """\
table: bevs
title: BEV rows
base: {{policy: sparsenav, policy_config: {{decision_maker: {maker}{extra}}}}}
splits: [{{benchmark: test-two, split: val_unseen, metrics: [sr]}}]
default: heading-up
rows:
  - {{name: global, set: {{bev_view: global_north_up}}}}
  - {{name: north-up, set: {{bev_view: agent_north_up, bev_size: [256, 256]}}}}
  - {{name: heading-up, set: {{}}}}
"""


def test_rows_that_differ_only_in_settings_the_maker_never_reads_are_one_run(two_bench, tmp_path):
    from types import SimpleNamespace

    from evaltool.ablate.outputs import shared_run_notes
    from evaltool.ablate.runner import plan
    from evaltool.ablate.suite import load_table

    table = load_table(write_table(tmp_path / "bevs.yaml", BEV_TABLE.format(maker="oracle", extra="")))
    _, runs, cell_run = plan([table], _options(two_bench, tmp_path / "o"))
    assert len(runs) == 1 and len(next(iter(runs.values())).labels) == 3  # oracle reads no BEV image
    notes = shared_run_notes(SimpleNamespace(runs=runs, cell_runs=cell_run), table)
    assert len(notes) == 1 and '"global", "north-up", "heading-up" are one run' in notes[0] and "`bev_view`" in notes[0]
    assert "frame_memory" not in notes[0]  # unread too, but these rows do not set it apart: not named
    two = load_table(write_table(tmp_path / "frames.yaml", BEV_TABLE.format(maker="oracle", extra="").replace(
        "set: {{bev_view: global_north_up}}".replace("{{", "{").replace("}}", "}"), "set: {frame_memory: 0}")))
    _, runs, cell_run = plan([two], _options(two_bench, tmp_path / "f"))
    assert len(runs) == 1
    note = shared_run_notes(SimpleNamespace(runs=runs, cell_runs=cell_run), two)[0]
    assert "`frame_memory`: the oracle decision maker reads no frames of E_t" in note and "`bev_view`" in note
    vlm = load_table(write_table(tmp_path / "bevs-vlm.yaml", BEV_TABLE.format(
        maker="vlm", extra=", decision_maker_config: {dry_run: true, client: {model: test-model}}")))
    _, runs, cell_run = plan([vlm], _options(two_bench, tmp_path / "v"))
    assert len(runs) == 3  # the VLM maker sends the BEV render: three runs
    assert shared_run_notes(SimpleNamespace(runs=runs, cell_runs=cell_run), vlm) == []


def test_a_depth_stride_other_than_the_cameras_own_is_said_under_the_table(two_bench, tmp_path):
    from types import SimpleNamespace

    from evaltool.ablate.outputs import depth_stride_notes
    from evaltool.ablate.runner import plan
    from evaltool.ablate.suite import load_table

    text = BEV_TABLE.format(maker="oracle", extra=", depth_stride: 2") + "  - {name: reference, run: {policy: reference}}\n"
    table = load_table(write_table(tmp_path / "strided.yaml", text))
    _, runs, cell_run = plan([table], _options(two_bench, tmp_path / "o"))
    notes = depth_stride_notes(SimpleNamespace(runs=runs, cell_runs=cell_run), table)  # test-two: the r2r camera
    assert len(notes) == 1 and 'every 2nd depth pixel along both axes in rows "global", "north-up", "heading-up"' in notes[0]
    assert "the automatic stride for this 256x256 camera is 1" in notes[0]
    plain = load_table(write_table(tmp_path / "plain.yaml", BEV_TABLE.format(maker="oracle", extra="")))
    _, runs, cell_run = plan([plain], _options(two_bench, tmp_path / "p"))
    assert depth_stride_notes(SimpleNamespace(runs=runs, cell_runs=cell_run), plain) == []


SHARED_POSES = """\
table: shared
title: Two rows that share their first poses
base: {policy: sparsenav, policy_config: {decision_maker: oracle, semantic_scope: none}, max_steps: 40}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr, spl, ne]}]
default: frontier
rows:
  - {name: frontier, set: {candidate_set: frontier}}
  - {name: local, set: {candidate_set: local}}
"""


def test_rows_are_the_same_with_and_without_the_frame_cache(two_bench, tmp_path, monkeypatch):
    """An episode's rows run one after the other in one worker, so the second casts from the first's
    frames wherever their poses agree; the rows equal those of a session without the cache (by the
    speed config or by its environment override), and so does the config hash of every run."""
    from evaltool.runs.speed import CACHE_ENV, SpeedConfig

    table = write_table(tmp_path / "shared.yaml", SHARED_POSES)
    monkeypatch.delenv(CACHE_ENV, raising=False)
    off = run_ablations([table], _options(two_bench, tmp_path / "off", speed=SpeedConfig(frame_cache_mb=0)))
    monkeypatch.setenv(CACHE_ENV, "0")
    env_off = run_ablations([table], _options(two_bench, tmp_path / "env-off"))
    monkeypatch.delenv(CACHE_ENV)
    on = run_ablations([table], _options(two_bench, tmp_path / "on"))  # jobs 1: in this process
    assert env_off.frames_cached == 0 and env_off.frames_cast == off.frames_cast
    assert sorted(on.runs) == sorted(off.runs) == sorted(env_off.runs)  # the same config hashes
    manifest = json.loads((next(iter(off.runs.values())).out / "manifest.json").read_text())
    assert manifest["config"]["speed"]["frame_cache_mb"] == 0  # the settings the run went by
    assert on.episodes_run == off.episodes_run == 12
    # the same frames, some of them from the cache; the session says how many
    assert off.frames_cached == 0 and on.frames_cached > 0 and on.frames_cast > 0
    assert on.frames_cast + on.frames_cached == off.frames_cast
    timing = json.loads((tmp_path / "on" / "ablate.json").read_text())["timing"]
    assert timing["sparse_frames"] == {"cast": on.frames_cast, "from_cache": on.frames_cached}
    assert _all_rows(on) == _all_rows(off)
    for st in on.runs.values():
        for name in ("predictions.json", "trajectories.jsonl"):
            assert (st.out / name).read_bytes() == (off.runs[st.key].out / name).read_bytes()


UNREAD_TABLE = """\
table: unread
title: Rows a maker cannot see
base: {policy: sparsenav, policy_config: {decision_maker: language-rules, semantic_scope: none}, max_steps: 30}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr, ne]}]
default: heading-up
rows:
  - {name: global, set: {bev_view: global_north_up}, paper: {sr: 0.303}, note: "the paper's worst view"}
  - {name: no frames, set: {frame_memory: 0}}
  - {name: frontier, set: {candidate_set: frontier}}
  - {name: heading-up, set: {}}
"""


def test_rows_whose_axis_the_maker_cannot_read_say_so_in_every_format(two_bench, tmp_path, capsys):
    """Under language-rules (reads no BEV image) the BEV-view row is the default's run: its cells say
    so instead of numbers; the default, the candidate-set row and the frame-memory row (E_t reaches the
    rules through the frame-recognition stand-in) keep theirs; every
    row names its stand-ins (markers and legend), the row's note is under the table, the paper column
    says what the paper ran; the session's end lists the stand-ins per row."""
    import csv
    import io

    from evaltool.ablate.outputs import unmeasured_cells
    from evaltool.ablate.summary import format_session

    path = write_table(tmp_path / "unread.yaml", UNREAD_TABLE)
    res = run_ablations([path], _options(two_bench, tmp_path / "out"))
    text = "not measurable with decision maker language-rules (reads no image)"
    split = "test-two/val_unseen"
    assert unmeasured_cells(res, res.tables[0]) == {("global", split): text}
    tdir = res.out / "tables"
    md = (tdir / "unread.md").read_text()
    head = md.splitlines()[2]
    assert head.startswith("| row | episodes | stand-ins | SR ↑ | NE ↓ | SR, paper (GPT-5) |")
    global_row = next(x for x in md.splitlines() if x.startswith("| global |"))
    assert global_row.count(text) == 2 and "| 30.3 |" in global_row
    frontier = next(x for x in md.splitlines() if x.startswith("| frontier |"))
    assert text not in frontier and "[" in frontier  # measured: a value with its interval
    no_frames = next(x for x in md.splitlines() if x.startswith("| no frames |"))
    assert text not in no_frames and "[" in no_frames  # frame memory is read (by the frame-recognition stand-in)
    against = md.split("**Failure breakdown**")[0].split("**Against the default")[-1]
    assert "- frontier" in against and "- no frames" in against and "- global" not in against  # no comparison
    assert "**Row notes:**\n- global: the paper's worst view" in md
    marks = frontier.split(" | ")[2]
    legend = md.split("**Stand-ins**")[1].split("\n\n")[0]
    assert marks and all(f"- {m}: " in legend for m in marks.split(","))
    assert "language-rules" in legend and "semantics: none" in legend and "frame recognition: privileged" in legend
    assert no_frames.split(" | ")[2] != marks  # with no frame in E_t the row has no frame-recognition stand-in
    rows = list(csv.DictReader(io.StringIO((tdir / "unread.csv").read_text())))
    g = [r for r in rows if r["row"] == "global"]
    assert {r["status"] for r in g} == {"not measurable"} and {r["value"] for r in g} == {""}
    assert {r["not_measurable"] for r in g} == {text} and g[0]["row_note"] == "the paper's worst view"
    assert g[0]["stand_ins"] == marks and "language-rules" in g[0]["stand_ins_text"]
    tex = (tdir / "unread.tex").read_text()
    assert tex.count(r"\textit{" + text + "}") == 2 and "Stand-ins per row" in tex  # the global row's two cells
    assert (tdir / "unread.png").stat().st_size > 0
    session = format_session(res)
    assert "stand-ins of this session:" in session and f"unread: global {marks}; no frames " in session


def test_set_overrides_every_base_and_a_maker_that_reads_images_measures_those_rows(two_bench, tmp_path):
    """``--set decision_maker=vlm`` (here a dry run): the same table, the BEV and frame rows now four
    runs, none of them 'not measurable'; a row's own ``set`` still wins over ``--set``."""
    from types import SimpleNamespace

    from evaltool.ablate.outputs import unmeasured_cells
    from evaltool.ablate.overrides import apply_sets, parse_sets
    from evaltool.ablate.runner import plan
    from evaltool.ablate.suite import load_table, row_mapping

    sets = parse_sets(["decision_maker=vlm", "decision_maker_config.dry_run=true",
                       "decision_maker_config.client.model=test-model", "candidate_set=local"])
    assert sets == {"decision_maker": "vlm", "candidate_set": "local",
                    "decision_maker_config": {"dry_run": True, "client": {"model": "test-model"}}}
    table, = apply_sets([load_table(write_table(tmp_path / "unread.yaml", UNREAD_TABLE))], sets)
    pcs = {r.name: row_mapping(table, r, table.splits[0])["policy_config"] for r in table.rows}
    assert pcs["frontier"]["candidate_set"] == "frontier" and pcs["global"]["candidate_set"] == "local"
    assert {pc["decision_maker"] for pc in pcs.values()} == {"vlm"}
    _, runs, cell_run = plan([table], _options(two_bench, tmp_path / "o"))
    assert len(runs) == 4
    assert unmeasured_cells(SimpleNamespace(runs=runs, cell_runs=cell_run), table) == {}
