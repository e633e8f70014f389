"""Reading YAML files (ablation tables, run configs, strategies, manifests, import profiles, reference
values) with one clear error line: the one YAML reader every command uses.

The documents are read with the YAML 1.2 core schema, not PyYAML's YAML 1.1 default: only
``true``/``false`` are booleans and only ``null``/``~``/an empty value is null, so ``cache_mode: off``
or ``name: no`` stay the text the user wrote; ``1e-3`` is a number and ``010`` is ten (YAML 1.1 reads
them as a string and as eight); ``2024-01-01`` and ``12:30`` stay text. On top of the schema:

- a key given twice in one mapping is an error naming both lines (YAML would keep the last silently);
- aliases may add at most :data:`MAX_ALIAS_EXPANSION` nodes to the document, counted on the composed
  node graph before anything is expanded ("billion laughs" documents are refused), and an alias
  inside its own anchor (a recursive document) is refused;
- a document nested too deeply for the parser, a file that is not UTF-8 text, or one that cannot be
  read is one ``ConfigError`` naming the file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from evaltool.errors import ConfigError, FileSystemError
from evaltool.io.files import why_missing

#: the most nodes aliases may add to a document (a node is a scalar, a list or a mapping); a real
#: config repeats a few blocks, a "billion laughs" document adds hundreds of millions
MAX_ALIAS_EXPANSION = 100_000

_Base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Duplicate(Exception):
    def __init__(self, key: Any, mark: Any, first: Any):
        super().__init__(key)
        self.key, self.mark, self.first = key, mark, first


class _Loader(_Base):  # type: ignore[misc, valid-type]
    """SafeLoader with the YAML 1.2 core schema's implicit types and duplicate-key refusal."""

    yaml_implicit_resolvers: dict = {}

    def construct_mapping(self, node, deep=False):  # noqa: D102 - PyYAML's hook
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # an unhashable key: PyYAML's own error names it
                if first is not None:
                    raise _Duplicate(key, key_node.start_mark, first)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):  # noqa: D102 - decimal, 0o octal, 0x hex (YAML 1.2 core)
        text = self.construct_scalar(node)
        sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
        if digits[:2] in ("0o", "0x"):
            return sign * int(digits[2:], 8 if digits[1] == "o" else 16)
        return sign * int(digits, 10)


_CORE_TYPES = (
    ("tag:yaml.org,2002:bool", r"true|True|TRUE|false|False|FALSE", "tTfF"),
    ("tag:yaml.org,2002:null", r"~|null|Null|NULL|", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:int", r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+", "-+0123456789"),
    ("tag:yaml.org,2002:float", r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                                r"|[-+]?(?:\.inf|\.Inf|\.INF)|\.nan|\.NaN|\.NAN", "-+0123456789."),
    ("tag:yaml.org,2002:merge", r"<<", "<"),
)
for _tag, _pattern, _first in _CORE_TYPES:
    _Loader.add_implicit_resolver(_tag, re.compile(rf"^(?:{_pattern})$"), list(_first))
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)


def _expanded_size(root: yaml.Node) -> int:
    """Nodes in the document once every alias is expanded, from the composed graph (where an alias
    is the anchored node itself, shared): each distinct node is visited once. A node that contains
    itself raises ``_Recursive``."""
    size: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in _children(node))
            continue
        if key in size:
            continue
        if key in on_path:
            raise _Recursive(node.start_mark)
        on_path.add(key)
        stack.append((node, True))
        for child in _children(node):
            if id(child) in on_path:
                raise _Recursive(child.start_mark)
            if id(child) not in size:
                stack.append((child, False))
    return size[id(root)]


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _distinct_nodes(root: yaml.Node) -> int:
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        stack.extend(_children(node))
    return len(seen)


class _Recursive(Exception):
    def __init__(self, mark: Any):
        super().__init__(mark)
        self.mark = mark


def _value_problem(exc: ValueError) -> str:
    """A number too long for Python to read (its digit limit) in a few words, else the text."""
    text = " ".join(str(exc).split())
    return "a number too long to read (over 4300 digits)" if "digits" in text else text


def _line(mark: Any) -> str:
    return f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""


def parse_yaml(text: str, path: str | Path, what: str = "YAML file") -> Any:
    """The parsed document of ``text`` (read from ``path``, named in errors); see the module's rules."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        added = _expanded_size(node) - _distinct_nodes(node)
        if added > MAX_ALIAS_EXPANSION:
            raise ConfigError(f"aliases expand the document by {added:,} nodes (more than {MAX_ALIAS_EXPANSION:,}); "
                              "refused unexpanded (an alias bomb?)", path=path)
        return loader.construct_document(node)
    except _Duplicate as exc:
        raise ConfigError(f"duplicate key {exc.key!r}{_line(exc.mark)} (first at line {exc.first.line + 1}); "
                          "YAML would keep only the last: remove one", path=path) from None
    except _Recursive as exc:
        raise ConfigError(f"recursive alias{_line(exc.mark)}: an alias inside its own anchor", path=path) from None
    except RecursionError:
        raise ConfigError(f"{what}: nested too deeply to read", path=path) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"invalid YAML{_line(mark)}: {' '.join(str(problem).split())}", path=path) from None
    except ValueError as exc:  # an integer beyond Python's digit limit
        raise ConfigError(f"invalid YAML value: {_value_problem(exc)}", path=path) from None
    finally:
        loader.dispose()


def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """The parsed document; a missing/unreadable file, text that is not UTF-8 or invalid YAML is a
    one-line ConfigError naming the file (and, for a syntax error, the line and column)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read {what}: {why_missing(p, FileSystemError.from_os_error(exc).message)}", path=p) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} is not UTF-8 text (byte {exc.start})", path=p) from None
    return parse_yaml(text, p, what)


def load_yaml_mapping(path: str | Path, what: str = "YAML file") -> dict[str, Any]:
    """A document that must be a mapping (an empty file is ``{}``); anything else is one ConfigError."""
    doc = load_yaml(path, what)
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(f"{what}: expected a mapping of settings, found {_kind(doc)}", path=path)
    return doc


def _kind(value: Any) -> str:
    return {list: "a list", str: "text", bool: "a boolean", int: "a number", float: "a number"}.get(type(value), type(value).__name__)
