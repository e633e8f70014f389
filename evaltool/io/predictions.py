"""Run predictions in the three formats in use, read into Trajectories.

- ``leaderboard``: the R2R-CE leaderboard JSON ``{episode_id: [{"position", "heading", "stop"}, ...]}``;
  the first record is the start pose, then one record per action (turns repeat positions); ``stop`` is
  true only on the final record, and only when STOP was called.
- ``leaderboard-dedup``: the same records with repeated positions dropped and the last ``stop`` forced to
  true by the producer; steps then count moves, not actions, and STOP cannot be told from a step limit.
- ``rxr-jsonl``: the RxR-CE JSON-lines ``{"instruction_id", "path": [[x, y, z], ...]}`` with de-duplicated
  positions; the path's end is where the agent stopped (the RxR-CE challenge convention).

``auto`` tells them apart by content. Several files merge by key; a key in two files is an error.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaltool.data.trajectory import Trajectory
from evaltool.errors import DataError
from evaltool.io.jsonfiles import load_json, load_json_lines, read_bytes
from evaltool.io.values import MAX_ABS_COORDINATE, as_points, has_bool

FORMATS = ("auto", "leaderboard", "leaderboard-dedup", "rxr-jsonl")


@dataclass(frozen=True)
class Predictions:
    """Trajectories keyed by episode id (or, for RxR JSON-lines, by instruction id)."""

    trajectories: dict[str, Trajectory]
    key: str  # "episode_id" or "instruction_id"
    formats: dict[str, str]  # file -> format read


def _looks_like_jsonl(path: Path) -> bool:
    head = read_bytes(path)[:4096].lstrip()
    if not head.startswith(b"{"):
        return False
    first_line = head.split(b"\n", 1)[0]
    return b'"path"' in first_line and (b'"instruction_id"' in first_line or b'"episode_id"' in first_line)


def _leaderboard_trajectory(key: str, records, path: Path) -> tuple[Trajectory, bool]:
    rec = f"episode {key}"
    if not isinstance(records, list):
        raise DataError(f"expected a list of step records, found {type(records).__name__}", path=path, record=rec)
    if not records:
        raise DataError("empty trajectory (expected at least the start pose)", path=path, record=rec)
    try:
        positions = [r["position"] for r in records]
        stops = [r.get("stop", False) for r in records]
        headings = [r.get("heading") for r in records]
    except (TypeError, KeyError) as exc:
        bad = next(i for i, r in enumerate(records) if not isinstance(r, dict) or "position" not in r)
        raise DataError(f"step {bad}: expected an object with a 'position' ({exc!r} missing)", path=path, record=rec) from None
    pos = as_points(positions, path=path, record=rec, what="position")
    if "stop" not in records[-1]:
        raise DataError(
            f"step {len(records) - 1} (the final record) has no 'stop': say whether STOP was called (true / false)",
            path=path, record=rec,
        )
    not_bool = [i for i, v in enumerate(stops) if type(v) is not bool]
    if not_bool:
        raise DataError(f"step {not_bool[0]}: 'stop' must be true or false, found {stops[not_bool[0]]!r}", path=path, record=rec)
    stop_idx = [i for i, s in enumerate(stops) if s]
    if stop_idx and stop_idx != [len(records) - 1]:
        raise DataError(
            f"stop=true at step {stop_idx[0]} of {len(records)}: STOP ends the episode, so only the final record may stop",
            path=path,
            record=rec,
        )
    head = None
    if all(h is not None for h in headings):
        bad_h = [i for i, h in enumerate(headings) if type(h) is bool or not isinstance(h, (int, float))]
        if bad_h:
            raise DataError(f"step {bad_h[0]}: 'heading' must be a number (radians), found {headings[bad_h[0]]!r}", path=path, record=rec)
        head = np.asarray(headings, dtype=float)
        if not np.isfinite(head).all():
            raise DataError(f"heading[{int(np.argmax(~np.isfinite(head)))}] is not finite", path=path, record=rec)
    has_repeats = bool(len(pos) > 1 and np.any(np.all(pos[1:] == pos[:-1], axis=1)))
    traj = Trajectory(episode_id=str(key), positions=pos, stop_called=bool(stop_idx), headings=head, num_actions=len(pos) - 1)
    return traj, has_repeats


def _read_all_at_once(data: dict, path: Path) -> tuple | None:
    """Vectorized reading of a well-formed leaderboard file into columns (keys, positions, headings,
    stop flags, episode bounds); ``None`` when anything is off (the per-episode reader then finds and
    names the problem). :func:`_columns_to_trajectories` makes the Trajectories."""
    lists = list(data.values())
    if not all(type(r) is list and r and type(r[-1]) is dict and "stop" in r[-1] for r in lists):
        return None
    try:
        flat = [r["position"] for recs in lists for r in recs]
        stops = [r.get("stop", False) for recs in lists for r in recs]
        heads = [r.get("heading") for recs in lists for r in recs]
        pos = np.array(flat, dtype=float)
        head = np.array(heads, dtype=float)
    except (TypeError, KeyError, ValueError, AttributeError):
        return None
    if pos.ndim != 2 or pos.shape[1] != 3 or head.shape != (len(pos),):
        return None
    if not (np.isfinite(pos).all() and np.isfinite(head).all() and set(map(type, stops)) <= {bool}):
        return None
    if np.abs(pos).max() > MAX_ABS_COORDINATE or any(type(h) is bool for h in heads):
        return None
    if ((pos == 0.0) | (pos == 1.0)).any() and has_bool(flat):  # a JSON true / false reads as 1.0 / 0.0
        return None
    counts = np.fromiter((len(r) for r in lists), dtype=np.int64, count=len(lists))
    ends = np.cumsum(counts) - 1
    stop_at = np.flatnonzero(np.asarray(stops, dtype=bool))
    is_end = np.zeros(len(pos), dtype=bool)
    is_end[ends] = True
    if not is_end[stop_at].all():  # a stop only on an episode's last record (np.isin would import numpy.ma: 15 ms)
        return None
    stopped = np.zeros(len(pos), dtype=bool)
    stopped[stop_at] = True
    same = np.all(pos[1:] == pos[:-1], axis=1)
    same[ends[:-1]] = False  # the next episode's start is not a repeat
    # the keys as one string: the parsed tree (whose strings the dict keys are) can then be freed
    # before any long-lived object exists, so its memory goes back instead of staying pinned by a
    # few survivors per allocator arena (the peak RSS of scoring a large file)
    keys = "\0".join(data)
    if keys.count("\0") != len(data) - 1:
        return None
    return keys, pos, head, stopped, ends - counts + 1, ends, bool(same.any())


def _columns_to_trajectories(columns: tuple) -> tuple[dict[str, Trajectory], bool]:
    keys, pos, head, stopped, starts, ends, any_repeats = columns
    out = {}
    for key, a, b in zip(keys.split("\0"), starts.tolist(), (ends + 1).tolist(), strict=True):
        out[key] = Trajectory(episode_id=key, positions=pos[a:b], stop_called=bool(stopped[b - 1]), headings=head[a:b],
                              num_actions=b - a - 1)
    return out, any_repeats


def read_leaderboard(path: str | Path, fmt: str = "auto") -> tuple[dict[str, Trajectory], str]:
    """A leaderboard-style JSON file -> ({episode_id: Trajectory}, format found)."""
    p = Path(path)
    data = load_json(p, reject_duplicate_keys=True)
    if not isinstance(data, dict):
        raise DataError("expected a JSON object {episode_id: [step records]}", path=p)
    if not data:
        raise DataError("the file holds no predictions", path=p)
    fast = _read_all_at_once(data, p)
    if fast is not None:
        del data  # see _read_all_at_once: free the parsed tree first
        out, any_repeats = _columns_to_trajectories(fast)
    else:
        out, any_repeats = {}, False
        for key, records in data.items():
            traj, repeats = _leaderboard_trajectory(str(key), records, p)
            any_repeats |= repeats
            out[str(key)] = traj
    if fmt == "auto":
        fmt = "leaderboard" if any_repeats else "leaderboard-dedup"
        if fmt == "leaderboard-dedup" and not all(t.stop_called for t in out.values()):
            fmt = "leaderboard"  # a dedup file forces every final stop to true
    return out, fmt


def read_rxr_jsonl(path: str | Path) -> dict[str, Trajectory]:
    """An RxR-CE JSON-lines file -> {instruction_id: Trajectory} (stop at the path's end)."""
    p = Path(path)
    out: dict[str, Trajectory] = {}
    for lineno, obj in load_json_lines(p):
        rec = f"line {lineno}"
        if not isinstance(obj, dict) or "path" not in obj:
            raise DataError("expected an object with 'instruction_id' and 'path'", path=p, record=rec)
        key = obj.get("instruction_id", obj.get("episode_id"))
        if key is None:
            raise DataError("missing field 'instruction_id'", path=p, record=rec)
        key = str(key)
        if key in out:
            raise DataError(f"duplicate instruction_id {key!r}", path=p, record=rec)
        pos = as_points(obj["path"], path=p, record=f"{rec} (instruction {key})", what="path")
        out[key] = Trajectory(episode_id=key, positions=pos, stop_called=True, num_actions=len(pos) - 1)
    if not out:
        raise DataError("the file holds no predictions", path=p)
    return out


def read_predictions(paths: Iterable[str | Path], fmt: str = "auto") -> Predictions:
    """Read and merge prediction files; the same key in two files is an error."""
    if fmt not in FORMATS:
        raise DataError(f"unknown prediction format {fmt!r}; valid: {', '.join(FORMATS)}")
    merged: dict[str, Trajectory] = {}
    origin: dict[str, Path] = {}
    formats: dict[str, str] = {}
    keys: set[str] = set()
    for path in paths:
        p = Path(path)
        if fmt == "rxr-jsonl" or (fmt == "auto" and _looks_like_jsonl(p)):
            trajs, found, key = read_rxr_jsonl(p), "rxr-jsonl", "instruction_id"
        else:
            trajs, found = read_leaderboard(p, fmt)
            key = "episode_id"
        keys.add(key)
        if len(keys) > 1:
            raise DataError("cannot merge RxR JSON-lines (keyed by instruction id) with leaderboard JSON (keyed by episode id)", path=p)
        for k, traj in trajs.items():
            if k in merged:
                raise DataError(f"prediction for {k} also in {origin[k]}", path=p, record=f"episode {k}")
            merged[k] = traj
            origin[k] = p
        formats[str(p)] = found
    if not formats:
        raise DataError("no prediction files given")
    return Predictions(trajectories=merged, key=keys.pop(), formats=formats)
