"""One base exception, one subclass per area.

Messages name the file, the record, what was expected and what was found. The CLI turns any
``EvaltoolError`` into one line on stderr and exit status 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations


class EvaltoolError(Exception):
    """Base class of every user-facing error of the toolkit."""

    def __init__(self, message: str, *, path: object | None = None, record: object | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.record = None if record is None else str(record)
        super().__init__(self.format())

    def format(self) -> str:
        parts = []
        if self.path:
            parts.append(self.path)
        if self.record is not None:
            parts.append(f"record {self.record}")
        prefix = ": ".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message


class DataError(EvaltoolError):
    """Malformed, inconsistent or missing input data (episodes, ground truth, predictions)."""


class ConfigError(EvaltoolError):
    """An invalid configuration value or command-line combination."""


class RegistryError(EvaltoolError):
    """An unknown or duplicate component name."""


class MetricError(EvaltoolError):
    """A metric cannot be computed from what the episode records."""


class SceneError(EvaltoolError):
    """A scene mesh or scene description that cannot be used."""


class SimulationError(EvaltoolError):
    """An invalid simulator state or request (e.g. a start outside navigable space)."""


class GeometryError(EvaltoolError):
    """Invalid geometric input (depth, intrinsics, poses) for the mapping code."""


class LogError(EvaltoolError):
    """A corrupt, truncated or unusable episode log or robot bag."""


class MissingExtraError(EvaltoolError):
    """A feature whose optional dependencies (an install extra such as ``vln-evaltool[sim]``) are not installed."""


class PerceptionError(EvaltoolError):
    """Unusable input to a perception component (instruction, mask, label, segmenter, memory)."""


class VLMError(EvaltoolError):
    """A VLM request that failed (transport, HTTP status, retries exhausted) or a replay-only cache miss."""


class FileSystemError(EvaltoolError):
    """A file-system operation that failed (permission, disk full, a path too long, a symlink loop, a
    file where a folder is needed, ...): the path and what happened, in one line."""

    #: errno -> what to say (and, where there is one, what to do)
    HINTS = {
        "ENOSPC": "no space left on the device; free some space and rerun",
        "EDQUOT": "disk quota exceeded; free some space and rerun",
        "EACCES": "permission denied",
        "EPERM": "operation not permitted",
        "EROFS": "read-only file system; choose a writable path",
        "ENAMETOOLONG": "file name or path too long",
        "ELOOP": "too many levels of symbolic links (a symlink loop?)",
        "ENOTDIR": "a part of the path is a file, not a folder",
        "EISDIR": "is a folder, expected a file",
        "ENOENT": "no such file or folder",
        "EEXIST": "already exists",
        "ENOTEMPTY": "folder not empty",
        "EMFILE": "too many open files",
        "EIO": "input/output error (a failing disk or network file system?)",
    }

    @classmethod
    def from_os_error(cls, exc: OSError) -> FileSystemError:
        """The error of ``exc``, naming its path(s) and what happened."""
        import errno as _errno

        name = _errno.errorcode.get(exc.errno or 0, "")
        what = cls.HINTS.get(name) or (exc.strerror or str(exc) or type(exc).__name__).lower()
        path = exc.filename
        if path is not None and exc.filename2 is not None:
            path = f"{exc.filename} -> {exc.filename2}"
        return cls(what, path=path)

    @classmethod
    def from_symlink_loop(cls, exc: RuntimeError) -> FileSystemError | None:
        """pathlib's ``RuntimeError('Symlink loop from ...')`` (Python < 3.13) as this error; ``None``
        for any other RuntimeError."""
        text = str(exc)
        prefix = "Symlink loop from "
        if not text.startswith(prefix):
            return None
        return cls(cls.HINTS["ELOOP"], path=text[len(prefix):].strip("'\""))
