"""Loading JSON / JSON-lines files, plain or gzipped, with one clear error per failure."""

from __future__ import annotations

import gzip
import json
import re
import zlib
from pathlib import Path
from typing import Any

from evaltool.errors import DataError


def _is_gzip(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(2) == b"\x1f\x8b"


def read_bytes(path: str | Path) -> bytes:
    """The file's bytes, decompressed when it is gzip (by content, not by name)."""
    p = Path(path)
    if not p.exists():
        raise DataError("file not found", path=p)
    if p.is_dir():
        raise DataError("is a directory, expected a file", path=p)
    try:
        if _is_gzip(p):
            with gzip.open(p, "rb") as fh:
                return fh.read()
        return p.read_bytes()
    except EOFError:
        raise DataError("truncated gzip stream (the file ends early)", path=p) from None
    except (gzip.BadGzipFile, zlib.error) as exc:
        raise DataError(f"corrupt gzip data ({exc})", path=p) from None
    except OSError as exc:
        raise DataError(f"cannot read ({exc.strerror or exc})", path=p) from None


def _decode(data: bytes, path: Path) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text (byte {exc.start}); is this a JSON file?", path=path) from None


def _reject_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return out


class _DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


# a key followed by a list of objects: the top-level entries of prediction files ``{"id": [{...}, ...]}``
_ENTRY_KEY = re.compile(r'"[^"\\]*"\s*:\s*\[\s*\{')


def _entry_count(text: str, expected: int) -> int:
    """How many ``"key": [{`` entries the text holds: ``[{`` counted directly (compact or default
    ``json.dumps`` output), the regex where that undercounts (pretty-printed files)."""
    quick = text.count("[{")
    return quick if quick >= expected else len(_ENTRY_KEY.findall(text))


def load_json(path: str | Path, *, reject_duplicate_keys: bool = False, entry_marker: str | None = None) -> Any:
    """Parse a JSON (or gzipped JSON) file; errors name the file, line and column.

    ``reject_duplicate_keys``: a top-level key given twice is an error (``json`` would keep the last
    silently). The check counts ``"key": [{`` entries in the text (fast) and re-parses with a
    duplicate-refusing hook only when there are more than the parsed object holds. ``entry_marker``:
    count this text (e.g. ``'"locations"'``, once per gt entry) instead of ``"key": [{``.
    """
    p = Path(path)
    text = _decode(read_bytes(p), p)
    try:
        data = json.loads(text)
        count = (lambda: text.count(entry_marker)) if entry_marker else (lambda: _entry_count(text, len(data)))
        if reject_duplicate_keys and isinstance(data, dict) and count() > len(data):
            json.loads(text, object_pairs_hook=_reject_duplicates)
        return data
    except _DuplicateKey as exc:
        raise DataError(f"duplicate key {exc.key!r}", path=p) from None
    except json.JSONDecodeError as exc:
        where = "unexpected end of data (truncated file?)" if exc.pos >= len(text.rstrip()) else exc.msg
        raise DataError(f"invalid JSON at line {exc.lineno} column {exc.colno}: {where}", path=p) from None


def load_json_lines(path: str | Path) -> list[tuple[int, Any]]:
    """Parse a JSON-lines file: ``[(line_number, value), ...]``, blank lines skipped."""
    p = Path(path)
    text = _decode(read_bytes(p), p)
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            out.append((lineno, json.loads(line)))
        except json.JSONDecodeError as exc:
            raise DataError(f"invalid JSON at line {lineno} column {exc.colno}: {exc.msg}", path=p) from None
    return out


def write_json(path: str | Path, obj: Any, *, indent: int | None = None) -> Path:
    """Write JSON, gzipped when the name ends in ``.gz`` (deterministic: mtime 0)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(obj, indent=indent, allow_nan=False).encode("utf-8")
    if p.suffix == ".gz":
        with open(p, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as fh:
            fh.write(data)
    else:
        p.write_bytes(data)
    return p
