import json
from pathlib import Path

import pytest

from evaltool.ablate.summary import _main, scaling_report
from evaltool.errors import ConfigError


def _session(root, name, rate, jobs, episodes=40, work=None, frames=None):
    """A session folder: its timing and, in two run folders, rows of ``work`` episode seconds in all
    (default: the wall time times the jobs); ``frames``: its ``sparse_frames`` record."""
    d = root / name
    d.mkdir(parents=True)
    seconds = episodes / rate
    timing = {"seconds": seconds, "episodes_run": episodes, "episodes_per_second": rate, "jobs": jobs}
    if frames is not None:
        timing["sparse_frames"] = frames
    (d / "ablate.json").write_text(json.dumps({"timing": timing}))
    work = seconds * jobs if work is None else work
    for run, n in (("aaa", episodes // 2), ("bbb", episodes - episodes // 2)):
        folder = d / "runs" / "gen-r2r.val_unseen" / run
        folder.mkdir(parents=True)
        rows = [json.dumps({"episode_id": str(i), "seconds": work / episodes}) for i in range(n)]
        (folder / "per_episode.jsonl").write_text("\n".join(rows) + "\n")


def test_scaling_report_gives_each_rounds_ratio_and_the_ratio_of_the_best_rounds(tmp_path):
    for suffix, rates in (("", ((2.0, 3.0), (1.6, 3.4))), ("-t1", ((1.9, 3.6), (2.0, 3.5)))):
        for r, (one, two) in enumerate(rates, start=1):
            _session(tmp_path, f"jobs1{suffix}-{r}", one, 1)
            _session(tmp_path, f"jobs2{suffix}-{r}", two, 2)
    defaults, _, one_thread, _ = scaling_report(str(tmp_path), 2).splitlines()
    assert "[defaults" in defaults and "best 2.000 episodes/s" in defaults and "best 3.400 episodes/s" in defaults
    assert "ratio 1.70x; per round 1.50x, 2.12x (2 rounds alternated, 40 episodes each" in defaults
    assert "[one ray-casting thread" in one_thread and "ratio 1.80x; per round 1.89x, 1.75x" in one_thread


def test_scaling_report_names_a_missing_session_and_refuses_bad_rounds(tmp_path, capsys):
    _session(tmp_path, "jobs1-1", 2.0, 1)
    with pytest.raises(ConfigError, match=r"jobs2-1/ablate.json: no session timing"):
        scaling_report(str(tmp_path), 1)
    with pytest.raises(ConfigError, match="expected a positive integer"):
        scaling_report(str(tmp_path), 0)
    assert _main([str(tmp_path), "x"]) == 2
    assert _main([str(tmp_path), "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err) and "jobs2-1" in err[1]


def test_scaling_report_bounds_the_ratio_by_the_episodes_own_seconds(tmp_path):
    """One job spends 30 s on its episodes, the pool's two workers 37.5 s together (each casts on
    one thread): 2 x 30 / 37.5 = 1.60x at most; a measured 1.50x is 94 % of that."""
    for suffix in ("", "-t1"):
        _session(tmp_path, f"jobs1{suffix}-1", 1.0, 1, work=30.0)
        _session(tmp_path, f"jobs2{suffix}-1", 1.5, 2, work=37.5)
    lines = scaling_report(str(tmp_path), 1).splitlines()
    assert len(lines) == 4
    assert lines[1] == ("  episode seconds: --jobs 1 30.0 s, --jobs 2 37.5 s (its workers summed): with no start-up "
                        "and no tail at most 1.60x; the pool reached 94 % of that")


def test_scaling_report_names_a_session_without_rows_or_with_a_bad_row(tmp_path, capsys):
    _session(tmp_path, "jobs1-1", 2.0, 1)
    _session(tmp_path, "jobs2-1", 3.0, 2)
    bad = next((tmp_path / "jobs2-1").glob("runs/*/bbb/per_episode.jsonl"))
    bad.write_text(bad.read_text() + '{"episode_id": "x"}\n')
    with pytest.raises(ConfigError, match=r"bbb/per_episode.jsonl: row 21 has no episode seconds"):
        scaling_report(str(tmp_path), 1)
    bad.write_text('{"episode_id": "0", "seconds": 1.0}\nnot json\n' + bad.read_text())
    assert _main([str(tmp_path), "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "line 2: invalid JSON" in err[0] and "bbb" in err[0]
    for f in (tmp_path / "jobs2-1").glob("runs/*/*/per_episode.jsonl"):
        f.unlink()
    with pytest.raises(ConfigError, match=r"jobs2-1: no per_episode.jsonl under runs/"):
        scaling_report(str(tmp_path), 1)


def test_scaling_report_gives_each_sessions_share_of_frames_from_the_cache_where_recorded(tmp_path):
    for suffix, one, two in (("", {"cast": 600, "from_cache": 400}, {"cast": 700, "from_cache": 300}),
                             ("-t1", {"cast": 5}, {"cast": 0, "from_cache": 0})):
        _session(tmp_path, f"jobs1{suffix}-1", 1.0, 1, frames=one)
        _session(tmp_path, f"jobs2{suffix}-1", 1.5, 2, frames=two)
    lines = scaling_report(str(tmp_path), 1).splitlines()
    assert lines[2] == "  sparse frames from the frame cache: --jobs 1 40.0 %, --jobs 2 30.0 %"
    assert len(lines) == 5  # the one-thread sessions' record lacks a count: no such line for them
    assert not any("frame cache" in line for line in lines[3:])


def test_the_session_summary_gives_the_share_of_frames_from_the_cache():
    from types import SimpleNamespace

    from evaltool.ablate.summary import format_session

    result = SimpleNamespace(tables=[], cells={}, runs={}, out=Path("out"), episodes_run=4, episodes_resumed=0,
                             seconds=2.0, episodes_per_second=2.0, jobs=2, executor="local", frames_cast=300,
                             frames_cached=100)
    text = format_session(result)
    assert "sparse frames: 400, 100 (25.0 %) from the frame cache" in text
    result.frames_cast = result.frames_cached = 0  # a fully resumed session: no line
    assert "sparse frames" not in format_session(result)
