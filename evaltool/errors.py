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
