"""Reading YAML files (manifests, run configs, reference values) with one clear error line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError


def _unique_key_loader():
    """PyYAML's SafeLoader refusing a key given twice in one mapping (the last would silently win)."""
    import yaml

    class UniqueKeyLoader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                if not isinstance(key, (str, int, float, bool)):
                    continue  # a complex key: PyYAML's own check refuses what it cannot hash
                if (type(key), key) in seen:
                    raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
                seen.add((type(key), key))
            return super().construct_mapping(node, deep)

    return UniqueKeyLoader


def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """The parsed document; a missing/unreadable file or invalid YAML is a one-line ConfigError
    naming the file (and, for a syntax error, the line and column)."""
    import yaml

    p = Path(path)
    try:
        return yaml.load(p.read_text(), Loader=_unique_key_loader())  # noqa: S506  (a SafeLoader subclass)
    except OSError as exc:
        raise ConfigError(f"cannot read {what} ({exc.strerror or exc})", path=p) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"invalid YAML{where}: {' '.join(str(problem).split())}", path=p) from None
