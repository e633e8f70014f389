"""Loading JSON / JSON-lines files, plain or gzipped, with one clear error per failure."""

from __future__ import annotations

import gzip
import json
import zlib
from pathlib import Path
from typing import Any

from evaltool.errors import DataError
from evaltool.io.files import why_missing, write_atomic


def _is_gzip(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(2) == b"\x1f\x8b"


def read_bytes(path: str | Path) -> bytes:
    """The file's bytes, decompressed when it is gzip (by content, not by name)."""
    p = Path(path)
    if not p.exists():
        raise DataError(why_missing(p, "file not found"), path=p)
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


class DuplicateKeyError(json.JSONDecodeError):
    """A key given twice in one JSON object (``json`` would keep the last silently); ``pos`` is the
    start of that object."""

    def __init__(self, key: str, doc: str = "", pos: int = 0):
        super().__init__(f"duplicate key {key!r} in this object (JSON keeps only the last)", doc, pos)
        self.key = key


def _reject_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise DuplicateKeyError(key)
            seen.add(key)
    return out


def _duplicate_position(text: str) -> tuple[str, int]:
    """The first duplicated key and the start of its object, from a second (pure-Python, slower)
    parse that knows where each object starts; only run once the fast parse found a duplicate."""
    import json.decoder
    import json.scanner

    decoder = json.JSONDecoder(object_pairs_hook=_reject_duplicates)

    def parse_object(s_and_end, *args, **kwargs):
        try:
            return json.decoder.JSONObject(s_and_end, *args, **kwargs)
        except DuplicateKeyError as exc:
            if not exc.doc:
                raise DuplicateKeyError(exc.key, s_and_end[0], s_and_end[1] - 1) from None
            raise

    decoder.parse_object = parse_object
    decoder.scan_once = json.scanner.py_make_scanner(decoder)
    try:
        decoder.decode(text)
    except DuplicateKeyError as exc:
        return exc.key, exc.pos
    return "", 0


def loads(text: str) -> Any:
    """``json.loads`` that refuses what it would otherwise read silently or crash on: a duplicate key
    (``DuplicateKeyError``, with the position of its object), a document nested too deeply, a number
    beyond Python's digit limit; each is a ``json.JSONDecodeError``, so one handler covers them all.
    A leading byte-order mark is skipped."""
    if text[:1] == "\ufeff":
        text = text[1:]
    try:
        return json.loads(text, object_pairs_hook=_reject_duplicates)
    except DuplicateKeyError:
        key, pos = _duplicate_position(text)
        raise DuplicateKeyError(key, text, pos) from None
    except RecursionError:
        raise json.JSONDecodeError("nested too deeply to read", text, 0) from None
    except json.JSONDecodeError:
        raise
    except ValueError as exc:  # an integer literal beyond sys.get_int_max_str_digits()
        if "digits" not in str(exc):
            raise
        raise json.JSONDecodeError("a number too long to read (over 4300 digits)", text, 0) from None


def _problem(exc: json.JSONDecodeError, text: str) -> str:
    if isinstance(exc, DuplicateKeyError):
        return f"duplicate key {exc.key!r} in the object at line {exc.lineno} column {exc.colno} (JSON keeps only the last)"
    if exc.pos == 0 and exc.msg.startswith(("nested", "a number")):
        return exc.msg
    where = "unexpected end of data (truncated file?)" if exc.pos >= len(text.rstrip()) else exc.msg
    return f"invalid JSON at line {exc.lineno} column {exc.colno}: {where}"


def parse_json(text: str, path: str | Path, *, record: object | None = None) -> Any:
    """``text`` (read from ``path``) parsed by :func:`loads`; any problem is one DataError naming the
    file (and ``record``, e.g. a line of a JSON-lines file)."""
    try:
        return loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(_problem(exc, text), path=path, record=record) from None


def load_json(path: str | Path, *, reject_duplicate_keys: bool = True, entry_marker: str | None = None) -> Any:
    """Parse a JSON (or gzipped JSON) file; errors name the file, line and column.

    A key given twice in any object is always an error (``json`` would keep the last silently); the
    two keyword arguments are accepted for older callers and change nothing.
    """
    p = Path(path)
    return parse_json(_decode(read_bytes(p), p), p)


def load_json_lines(path: str | Path) -> list[tuple[int, Any]]:
    """Parse a JSON-lines file: ``[(line_number, value), ...]``, blank lines skipped."""
    p = Path(path)
    text = _decode(read_bytes(p), p)
    out = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            out.append((lineno, loads(line)))
        except DuplicateKeyError as exc:
            raise DataError(f"line {lineno}: duplicate key {exc.key!r} (JSON keeps only the last)", path=p) from None
        except json.JSONDecodeError as exc:
            raise DataError(f"invalid JSON at line {lineno} column {exc.colno}: {exc.msg}", path=p) from None
    return out


def write_json(path: str | Path, obj: Any, *, indent: int | None = None) -> Path:
    """Write JSON atomically (nothing half-written on a failure), gzipped when the name ends in
    ``.gz`` (deterministic: mtime 0)."""
    import io


    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    data = json.dumps(obj, indent=indent, allow_nan=False).encode("utf-8")
    if p.suffix == ".gz":
        buf = io.BytesIO()
        with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0) as fh:
            fh.write(data)
        data = buf.getvalue()
    return write_atomic(p, data)
