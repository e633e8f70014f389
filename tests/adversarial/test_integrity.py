"""Integrity checks that check: a damaged chunk is damaged (``inspect``, ``score``, ``replay``), whatever
the summary says; a run folder's listed log that is gone is named (``score RUN_DIR``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.adversarial.conftest import Unchanged, assert_error, run_cli

# --- damaging one chunk of a real log -----------------------------------------------------------


def _chunks(path: Path):
    """(chunk index, its topics) of every chunk, in file order."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return [(ci, {s.channels[i].topic for i in ci.message_index_offsets})
            for ci in sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset)]


def _data_span(path: Path, ci) -> tuple[int, int]:
    """(first byte, length) of a chunk's compressed records (after its header fields)."""
    import struct

    with open(path, "rb") as f:
        f.seek(ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4)
        (n,) = struct.unpack("<I", f.read(4))
        start = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + n + 8
    return start, ci.compressed_size


def damage(src: Path, dst: Path, *, how: str = "zeros", want=lambda topics: True, last: bool = False) -> Path:
    """A copy of ``src`` with one chunk damaged (the largest, or the last, whose topics ``want`` accepts):
    ``zeros``: 4 KiB of zeros in the middle of its records (all of them when shorter); ``flip``: one byte
    inverted; ``header``: its uncompressed size zeroed. The summary section is untouched."""
    import struct

    picked = [ci for ci, topics in _chunks(src) if want(topics)]
    ci = picked[-1] if last else max(picked, key=lambda c: c.compressed_size)
    data = bytearray(src.read_bytes())
    start, n = _data_span(src, ci)
    if how == "zeros":
        k = min(4096, n)
        off = start + (n - k) // 2
        data[off:off + k] = bytes(k)
    elif how == "flip":
        data[start + n // 2] ^= 0xFF
    elif how == "header":
        at = ci.chunk_start_offset + 9 + 16
        data[at:at + 8] = struct.pack("<Q", 0)
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(bytes(data))
    return dst


def _written_log(path: Path, compression: str, n: int = 40) -> Path:
    from evaltool.logs.writer import EpisodeLogWriter, LogConfig
    from tests.logs.conftest import make_episode, make_observation

    cfg = LogConfig(rgb_format="png", compression=compression, chunk_size_bytes=32 << 10)
    with EpisodeLogWriter(path, cfg) as w:
        w.write_episode(make_episode("5"))
        for i in range(n):
            t = i * 100_000_000
            w.write_step(t, i, [1.0, 0.0, 2.0 - 0.05 * i], 0.1 * i, None if i == 0 else "FORWARD", stop=i == n - 1,
                         distance_to_goal=5.0 - 0.1 * i)
            w.write_observation(make_observation(i), t)
            w.write_decision(t, i, 0, f"rationale {i}")
    return path


@pytest.fixture
def run_copy(recorded_run, tmp_path) -> Path:
    run, _ = recorded_run
    dst = tmp_path / "run"
    shutil.copytree(run, dst)
    return dst


def _images(topics):
    return "/camera/depth" in topics


def _steps(topics):
    return "/agent/step" in topics


# --- inspect ------------------------------------------------------------------------------------

@pytest.mark.bad_input("integrity", "inspect")
@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_inspect_reports_4_kib_of_zeros_inside_a_chunk(compression, tmp_path, capsys):
    log = damage(_written_log(tmp_path / "src.mcap", compression), tmp_path / "z.mcap", want=_images)
    guard = Unchanged(tmp_path)
    code, out, err = run_cli(capsys, "inspect", log)
    line = assert_error(code, err, log, "is damaged", "`evaltool inspect --recover`")
    assert "chunk " in line and "/camera/depth" in line and out == ""
    guard.check()


@pytest.mark.bad_input("integrity", "inspect")
def test_inspect_reports_zeros_inside_a_recorded_runs_image_chunk(run_copy, tmp_path, capsys):
    log = damage(run_copy / "episodes" / "1.mcap", tmp_path / "z.mcap", want=_images)
    code, _, err = run_cli(capsys, "inspect", log)
    assert_error(code, err, log, "is damaged", "--recover")


@pytest.mark.bad_input("integrity", "inspect")
@pytest.mark.parametrize("how", ["flip", "header"])
def test_inspect_reports_a_flipped_byte_or_a_bad_chunk_header(how, tmp_path, capsys):
    log = damage(_written_log(tmp_path / "src.mcap", "zstd"), tmp_path / f"{how}.mcap", how=how, want=_steps)
    code, _, err = run_cli(capsys, "inspect", log)
    assert_error(code, err, log, "is damaged", "/agent/step")


@pytest.mark.bad_input("integrity", "inspect")
def test_inspect_recover_on_a_damaged_chunk_lists_what_reads_and_says_damaged(tmp_path, capsys):
    src = _written_log(tmp_path / "src.mcap", "zstd")
    log = damage(src, tmp_path / "z.mcap", want=_steps, last=True)
    code, out, err = run_cli(capsys, "inspect", log, "--recover")
    assert code == 0, err
    assert "mcap (recovered)" in out and "damaged: damaged after" in out
    counts = {ln.split()[0]: int(ln.split()[-1]) for ln in out.splitlines()[4:]}
    assert 0 < counts["/agent/step"] < 40  # the steps before the damaged chunk, none after it


def test_inspect_of_an_intact_log_reads_every_chunk_and_reports_no_damage(tmp_path, capsys):
    from evaltool.logs.reader import EpisodeLogReader

    log = _written_log(tmp_path / "ok.mcap", "zstd")
    with EpisodeLogReader(log) as r:
        assert r.verify() is None and len(_chunks(log)) > 3
    code, out, err = run_cli(capsys, "inspect", log)
    assert code == 0 and "damaged" not in out and "/agent/step" in out


# --- score RUN_DIR ------------------------------------------------------------------------------

@pytest.mark.bad_input("integrity", "score")
def test_score_names_a_listed_log_of_a_finished_episode_that_is_missing(run_copy, capsys):
    (run_copy / "episodes" / "3.mcap").unlink()
    guard = Unchanged(run_copy)
    code, out, err = run_cli(capsys, "score", run_copy)
    assert_error(code, err, run_copy / "episodes" / "3.mcap", "finished episode 3", "listed in manifest.json", "missing")
    assert out == ""
    guard.check()


@pytest.mark.bad_input("integrity", "score")
def test_score_counts_every_missing_listed_log(run_copy, capsys):
    for eid in ("2", "4"):
        (run_copy / "episodes" / f"{eid}.mcap").unlink()
    code, _, err = run_cli(capsys, "score", run_copy)
    assert_error(code, err, "2.mcap", "2 listed logs of finished episodes are missing: 2, 4")


@pytest.mark.bad_input("integrity", "score")
def test_score_refuses_a_listed_log_that_is_a_folder(run_copy, capsys):
    log = run_copy / "episodes" / "1.mcap"
    log.unlink()
    log.mkdir()
    code, _, err = run_cli(capsys, "score", run_copy)
    assert_error(code, err, log, "is a folder")


@pytest.mark.bad_input("integrity", "score")
def test_score_of_the_episodes_folder_also_names_the_missing_log(run_copy, capsys):
    (run_copy / "episodes" / "2.mcap").unlink()
    code, _, err = run_cli(capsys, "score", run_copy / "episodes")
    assert_error(code, err, "2.mcap", "missing")


@pytest.mark.bad_input("integrity", "score")
def test_score_refuses_a_log_whose_step_chunk_fails_its_crc(run_copy, capsys):
    log = run_copy / "episodes" / "2.mcap"
    damage(log, log, how="flip", want=_steps)
    code, _, err = run_cli(capsys, "score", run_copy)
    assert_error(code, err, log, "corrupt chunk")


def test_score_of_a_failed_episode_that_never_opened_its_log_is_a_note(run_copy, capsys):
    """A failed episode whose log was listed but never created (the recorder could not open it) is not
    scored, and said; an ok episode's missing log is the error above."""
    rows = [json.loads(x) for x in (run_copy / "per_episode.jsonl").read_text().splitlines()]
    rows[2].update(status="failed", error="OSError: the log could not be opened")
    (run_copy / "per_episode.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run_copy / "episodes" / "3.mcap").unlink()
    code, out, err = run_cli(capsys, "score", run_copy, "--format", "json", "--bootstrap", "20")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["episodes"] == 3 and any("1 failed episode(s) without a log not scored: 3" in n for n in doc["notes"])


def test_score_of_an_unfinished_episodes_missing_log_is_only_a_note(run_copy, capsys):
    """An episode without a row was never finished: its log (present or not) is not scored, not an error."""
    rows = (run_copy / "per_episode.jsonl").read_text().splitlines()
    (run_copy / "per_episode.jsonl").write_text("\n".join(rows[:3]) + "\n")
    (run_copy / "episodes" / "4.mcap").unlink()
    code, out, err = run_cli(capsys, "score", run_copy, "--format", "json", "--bootstrap", "20")
    assert code == 0, err
    assert json.loads(out)["episodes"] == 3


# --- replay -------------------------------------------------------------------------------------

@pytest.fixture
def geometry(tmp_path) -> Path:
    p = tmp_path / "geo.yaml"
    p.write_text("label: geometry\ndecisions: false\npolicy_config: {candidate_set: frontier+front}\n")
    return p


@pytest.mark.bad_input("integrity", "replay")
def test_replay_of_a_log_with_a_damaged_image_chunk_fails_with_the_hint(run_copy, geometry, tmp_path, capsys):
    log = damage(run_copy / "episodes" / "1.mcap", tmp_path / "logs" / "1.mcap", want=_images, last=True)
    code, _, err = run_cli(capsys, "replay", log, "--strategy", geometry, "--format", "json")
    assert code == 2 and "Traceback" not in err
    assert str(log) in err and "corrupt chunk" in err and "--recover" in err


@pytest.mark.bad_input("integrity", "replay")
def test_replay_recover_reads_a_chunk_damaged_log_up_to_the_damage(run_copy, geometry, tmp_path, capsys):
    log = damage(run_copy / "episodes" / "1.mcap", tmp_path / "logs" / "1.mcap", want=_images, last=True)
    code, out, err = run_cli(capsys, "replay", log, "--strategy", geometry, "--recover", "--format", "json")
    assert code == 0, err
    (row,) = json.loads(out)["rows"]
    assert row["status"] == "ok" and row["truncated"]["damage"] and 0 < row["frames"]
    full = json.loads(run_cli(capsys, "replay", run_copy / "episodes" / "1.mcap", "--strategy", geometry,
                              "--format", "json")[1])["rows"][0]
    assert row["frames"] < full["frames"]  # the frames after the damaged chunk are not read
