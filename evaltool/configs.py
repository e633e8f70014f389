"""Building config dataclasses from YAML mappings, validated against their fields.

Unknown keys, wrong types and nested dataclasses are checked recursively; the error names the file
and the dotted key (``policy_config.candidates.local_distance``). Configs are frozen dataclasses, so
they are read-only once built; an override mapping replaces only the keys it names.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError

_SCALARS = (bool, int, float, str)


#: words YAML 1.1 read as booleans; the YAML 1.2 reader keeps them as text
YAML11_BOOLEANS = frozenset({"yes", "no", "on", "off", "y", "n"})


def check_probabilities(config: Any, names: tuple[str, ...], prefix: str) -> None:
    """Each field of ``names`` of ``config`` a probability in [0, 1]; else a ConfigError naming
    ``prefix.name`` (the config's key in a run config) and the value."""
    for name in names:
        v = getattr(config, name)
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"{prefix}.{name} = {v!r}: expected a probability in [0, 1]")


def not_text_hint(value: Any) -> str:
    """What to write instead when text is expected and YAML gave a null or a boolean."""
    if value is None:
        return "expected text, found null (YAML reads an empty value, ~ and null as null): write the text, quoted"
    return f"expected text, found the boolean {str(value).lower()}: quote it ('{str(value).lower()}') if you mean the word"


def text_value(value: Any, where: str, path=None, record: object | None = None) -> str:
    """``value`` as text: a string, or a number as YAML read it (``2024``); a null or a boolean is
    refused with the fix (what a plain ``str()`` would silently turn into ``'None'`` or ``'True'``)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return str(value)
    if value is None or isinstance(value, bool):
        raise ConfigError(f"{where}: {not_text_hint(value)}", path=path, record=record)
    raise ConfigError(f"{where} = {value!r}: expected text", path=path, record=record)


def _check_scalar(tp: type, value: Any, where: str, path) -> Any:
    if tp is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{where} = {value!r}: expected a finite number", path=path)
        return float(value)
    if tp is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if tp in (bool, str) and isinstance(value, tp):
        return value
    if tp is str and (value is None or isinstance(value, bool)):
        raise ConfigError(f"{where} = {value!r}: {not_text_hint(value)}", path=path)
    if tp is bool and isinstance(value, str) and value.lower() in YAML11_BOOLEANS:
        raise ConfigError(f"{where} = {value!r}: expected bool: write true or false (yes/no/on/off are text in YAML 1.2)", path=path)
    raise ConfigError(f"{where} = {value!r}: expected {tp.__name__}", path=path)


def _convert(tp: Any, value: Any, where: str, path) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        real = [a for a in args if a is not type(None)]
        if len(real) == 1:  # Optional[X]: X's own message (e.g. a nested config's bad field) says more
            return _convert(real[0], value, where, path)
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, where, path)
            except ConfigError as exc:
                errors.append(exc.message)
        raise ConfigError(f"{where} = {value!r}: expected {' or '.join(getattr(a, '__name__', str(a)) for a in args)}", path=path)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {value!r}: expected a list", path=path)
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]", path) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{where} = {value!r}: expected {len(args)} values", path=path)
        return tuple(_convert(a, v, f"{where}[{i}]", path) for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        return build_dataclass(tp, value, path=path, where=where)
    if tp is Any:
        return value
    if tp in _SCALARS:
        return _check_scalar(tp, value, where, path)
    raise ConfigError(f"{where}: unsupported config field type {tp!r}", path=path)


def build_dataclass(cls: type, mapping: Mapping[str, Any] | None, *, base: Any = None, path: str | Path | None = None,
                    where: str = "") -> Any:
    """An instance of the dataclass ``cls`` from ``mapping``; keys not given keep ``base``'s values
    (or the defaults). Nested dataclass fields take nested mappings, merged the same way."""
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, found {type(mapping).__name__}", path=path)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        raise ConfigError(f"unknown key {key!r}; valid keys: {', '.join(sorted(fields))}", path=path)
    values = {}
    for name, value in mapping.items():
        key = f"{where}.{name}" if where else name
        tp = hints[name]
        if dataclasses.is_dataclass(tp) and isinstance(value, Mapping):
            nested_base = getattr(base, name) if base is not None else None
            values[name] = build_dataclass(tp, value, base=nested_base, path=path, where=key)
        else:
            values[name] = _convert(tp, value, key, path)
    try:
        if base is not None:
            return dataclasses.replace(base, **values)
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{where + ': ' if where else ''}{exc.message}", path=path) from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}", path=path) from None


def to_plain(obj: Any) -> Any:
    """A JSON-ready copy of a (nested) config dataclass: tuples become lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items()}
    return obj
