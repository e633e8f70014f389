"""One rule for every path a command writes (checked before any work starts).

1. An output may never be an input of the same command (the same file, by resolved path or inode,
   or a path inside an input folder).
2. A file output that is an existing folder, or a folder output that is an existing file, is refused.
3. An existing output that is not ours (``ours(path)`` is false: not a file this toolkit wrote) is
   refused unless the command's overwrite flag is given.

Every refusal is one :class:`ConfigError` naming the path and the flag that would allow it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path

from evaltool.errors import ConfigError

#: the MCAP profile of our episode logs (their header holds it within the first bytes)
EPISODE_LOG_PROFILE = b"evaltool.episode"


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and a.samefile(b)
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False


def check_not_input(path: str | Path, inputs: Iterable[str | Path | None], *, what: str) -> None:
    """Rule 1: ``path`` is none of ``inputs`` and lies inside none of the input folders."""
    p = Path(path)
    for raw in inputs:
        if raw is None:
            continue
        src = Path(raw)
        if _same(p, src) or (src.is_dir() and _inside(p, src)):
            raise ConfigError(f"{what} is also an input of this command ({src}); choose another output path", path=p)


def check_output_file(
    path: str | Path,
    *,
    inputs: Iterable[str | Path | None] = (),
    overwrite: bool = False,
    flag: str = "--overwrite",
    what: str = "output",
    ours: Callable[[Path], bool] | None = None,
) -> Path:
    """The three rules for an output file; returns the path."""
    p = Path(path)
    check_not_input(p, inputs, what=what)
    if p.is_dir():
        raise ConfigError(f"{what} is an existing folder; give a file path", path=p)
    if p.exists() and not overwrite and not (ours is not None and ours(p)):
        raise ConfigError(f"{what} exists and was not written by evaltool; pass {flag} to replace it", path=p)
    parent = next((q for q in p.parents if q.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ConfigError(f"{what}: {parent} is a file, not a folder", path=p)
    return p


def check_output_dir(path: str | Path, *, inputs: Iterable[str | Path | None] = (), what: str = "output folder") -> Path:
    """Rules 1 and 2 for an output folder (what may be replaced inside it is the writer's business)."""
    p = Path(path)
    check_not_input(p, inputs, what=what)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} is an existing file; give a folder path", path=p)
    parent = next((q for q in p.parents if q.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ConfigError(f"{what}: {parent} is a file, not a folder", path=p)
    return p


def is_episode_log(path: Path) -> bool:
    """Whether ``path`` is an MCAP episode log this toolkit wrote (profile in its header)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
    except OSError:
        return False
    return head.startswith(b"\x89MCAP") and EPISODE_LOG_PROFILE in head


def is_per_episode_jsonl(path: Path, text_keys: tuple[str, ...] = ()) -> bool:
    """Whether ``path`` looks like ``score --per-episode`` output: JSON objects with an ``episode_id``
    and numeric (or null) metric values, line after line (the first 20 lines are checked); the keys in
    ``text_keys`` may hold text instead."""
    try:
        with open(path, encoding="utf-8") as fh:
            lines = [fh.readline() for _ in range(20)]
    except (OSError, UnicodeDecodeError):
        return False
    lines = [line for line in lines if line.strip()]
    if not lines:
        return True  # an empty file holds nothing to lose
    for line in lines:
        try:
            row = json.loads(line)
        except ValueError:
            return False
        if not isinstance(row, dict) or "episode_id" not in row:
            return False
        if not all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) or (k in text_keys and isinstance(v, str))
                   for k, v in row.items() if k != "episode_id"):
            return False
    return True
