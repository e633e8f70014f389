"""One rule for every path a command writes (checked before any work starts).

1. An output may never be an input of the same command (the same file, by resolved path or inode,
   or a path inside an input folder).
2. A file output that is an existing folder, or a folder output that is an existing file, is refused.
3. An existing output that is not ours (``ours(path)`` is false: not a file this toolkit wrote) is
   refused unless the command's overwrite flag is given (:func:`check_output_file`, and
   :func:`check_folder_outputs` for the files a command writes into a folder).
4. A name that becomes a file or folder name (a table id, a benchmark or split name, a row name, an
   episode id in a log's file name) is a plain name (:func:`check_plain_name`): never a path.

Every refusal is one :class:`ConfigError` naming the path (or the file and key of the name) and the
flag that would allow it.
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


def check_folder_outputs(
    folder: str | Path,
    names: Iterable[str],
    *,
    ours: Callable[[str], bool],
    overwrite: bool = False,
    flag: str = "--overwrite",
    what: str = "output folder",
) -> None:
    """Rule 3 for the files a command writes into ``folder`` (``names`` relative to it): an existing one
    that ``ours(name)`` does not recognise is refused unless ``overwrite``; one that is a folder always."""
    root = Path(folder)
    if not root.is_dir():
        return
    foreign = []
    for name in names:
        p = root / name
        if p.is_dir():
            raise ConfigError(f"{what}: {name} is an existing folder where a file is written; move it away", path=root)
        if p.exists() and not ours(name):
            foreign.append(name)
    if foreign and not overwrite:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        raise ConfigError(f"{what} holds {', '.join(foreign[:3])}{more}, not written by evaltool; pass {flag} to "
                          "replace it, or choose another folder", path=root)


#: the longest plain name, in UTF-8 bytes (file systems allow 255 per path component, suffixes included)
MAX_NAME_BYTES = 128


def plain_name_problem(value: object) -> str | None:
    """Why ``value`` cannot be a file or folder name of its own, ``None`` when it can."""
    if not isinstance(value, str):
        return f"is {type(value).__name__}, not text (quote it)"
    if not value:
        return "is empty"
    if "\x00" in value:
        return "holds a NUL character"
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        return "holds a control character"
    if "/" in value or "\\" in value:
        return "holds a path separator (/ or \\)"
    if value.startswith("."):
        return "starts with a dot (a parent folder, the folder itself or a hidden file)"
    if value != value.strip():
        return "starts or ends with white space"
    if len(value.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        return f"is longer than {MAX_NAME_BYTES} bytes"
    return None


def check_plain_name(value: object, *, key: str, path: str | Path | None = None, record: object | None = None) -> str:
    """``value`` when it is a plain name (it becomes a file or folder name); else a ``ConfigError`` naming
    the file and ``key``."""
    why = plain_name_problem(value)
    if why is not None:
        raise ConfigError(f"{key} = {value!r} {why}: it becomes a file or folder name, so it must be a plain name "
                          "(no /, \\, leading dot, NUL or control characters)", path=path, record=record)
    return value  # type: ignore[return-value]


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
