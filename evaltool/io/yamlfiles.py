"""Reading YAML files (manifests, run configs, reference values) with one clear error line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError


def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """The parsed document; a missing/unreadable file or invalid YAML is a one-line ConfigError
    naming the file (and, for a syntax error, the line and column)."""
    import yaml

    p = Path(path)
    try:
        return yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read {what} ({exc.strerror or exc})", path=p) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"invalid YAML{where}: {' '.join(str(problem).split())}", path=p) from None
