"""Writing a file so that a failure leaves nothing half-written: the one atomic writer.

The data goes to a temporary file beside the target, is flushed to disk, and is renamed over the
target; on any failure (disk full, permission, a path too long, ...) the temporary file is removed,
the target is as it was, and the error is one :class:`FileSystemError` naming the target.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator
from pathlib import Path

from evaltool.errors import FileSystemError


@contextlib.contextmanager
def naming(path: str | Path) -> Iterator[None]:
    """Any ``OSError`` inside the block becomes a FileSystemError naming ``path`` where the error
    names no file itself (a ``write`` that hits a full disk names none)."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            exc.filename = str(path)
        raise FileSystemError.from_os_error(exc) from None


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text is UTF-8) to ``path`` atomically; returns the path. A target that exists
    and is not a regular file (``/dev/stdout``, a pipe) is written in place, never replaced."""
    p = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with naming(p):
        special = p.exists() and not p.is_file()
    if special:
        with naming(p), open(p, "wb") as fh:
            fh.write(raw)
        return p
    # one temporary name per process and thread (the VLM cache writes from several threads), short
    # enough wherever the target's name fits
    tmp = p.with_name(f".{p.name[:200]}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            if exc.filename in (None, str(tmp)):  # the temporary file is ours: name the target
                exc.filename, exc.filename2 = str(p), None
            raise FileSystemError.from_os_error(exc) from None
        raise
    return p


def why_missing(path: str | Path, default: str = "no such file or folder") -> str:
    """Why ``path`` cannot be opened though it was named: a symlink loop, a symbolic link to a
    missing target, a part of the path that is a file, or ``default`` (it does not exist)."""
    import errno

    p = Path(path)
    try:
        os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ENOENT and p.is_symlink():
            return f"a symbolic link to a missing target ({os.readlink(p)})"
        if exc.errno in (errno.ELOOP, errno.ENOTDIR, errno.ENAMETOOLONG, errno.EACCES):
            return FileSystemError.from_os_error(exc).message
    return default
