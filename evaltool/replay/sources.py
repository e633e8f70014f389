"""What a replay reads: episode logs given as files, folders of logs or run folders, with their context
(the run's manifest: preset and scenes root) and any truth sidecar beside a log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.errors import LogError
from evaltool.io.run_files import read_manifest
from evaltool.logs.truth import sidecar_path


@dataclass(frozen=True)
class ReplaySource:
    """One episode log and where it came from.

    Attributes:
        log: the ``.mcap`` episode log.
        run_dir: the run folder that recorded it (``<run>/episodes/<id>.mcap``), where it is one.
        manifest: that run's ``manifest.json`` (preset, scenes root, policy config), or ``None``.
        sidecar: a ``<log stem>.truth.json`` truth sidecar beside the log, where present.
    """

    log: Path
    run_dir: Path | None = None
    manifest: dict[str, Any] | None = None
    sidecar: Path | None = None

    @property
    def preset(self) -> str | None:
        p = (self.manifest or {}).get("preset")
        return p.get("name") if isinstance(p, dict) else None

    @property
    def scenes_root(self) -> str | None:
        d = (self.manifest or {}).get("dataset")
        return d.get("scenes_root") if isinstance(d, dict) else None


def _source(log: Path, run_dir: Path | None) -> ReplaySource:
    if run_dir is None and log.parent.name == "episodes" and (log.parent.parent / "manifest.json").is_file():
        run_dir = log.parent.parent
    side = sidecar_path(log)
    return ReplaySource(log=log, run_dir=run_dir, manifest=read_manifest(run_dir) if run_dir else None,
                        sidecar=side if side.is_file() else None)


def find_sources(paths: list[str | Path]) -> list[ReplaySource]:
    """Every episode log named by ``paths``: ``.mcap`` files, run folders (their ``episodes/``) or folders of logs."""
    if not paths:
        raise LogError("no episode log or run folder given")
    out: list[ReplaySource] = []
    seen: set[Path] = set()
    for raw in paths:
        p = Path(raw)
        if p.is_file():
            if p.suffix != ".mcap":
                raise LogError("not an episode log (expected a .mcap file or a run folder)", path=p)
            found = [_source(p, None)]
        elif p.is_dir():
            run_dir = p if (p / "episodes").is_dir() else None
            logs = sorted((p / "episodes").glob("*.mcap")) if run_dir else sorted(p.glob("*.mcap"))
            if not logs:
                raise LogError("no *.mcap episode logs here (nor in episodes/)", path=p)
            found = [_source(f, run_dir) for f in logs]
        else:
            raise LogError("no such episode log or run folder", path=p)
        for s in found:
            key = s.log.resolve()
            if key not in seen:
                seen.add(key)
                out.append(s)
    return out
