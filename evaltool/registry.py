"""A generic typed registry: one instance per kind of component.

Components register with a decorator; duplicate names are refused, and so is an object that is not of
the registry's ``base`` type (checked at registration, not at first use); an unknown name raises a
``RegistryError`` that lists the valid names and suggests the closest one.

A component with settings declares them as a ``Config`` dataclass on its class. A config field naming
a component (``trigger: str = component(TRIGGERS, "subinstruction")``) says which registry resolves it,
so ablation tables and run configs accept whatever is registered there; :meth:`Registry.spec` turns a
name and its settings (a mapping from YAML, or the ``Config`` itself) into a :class:`ComponentSpec`.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from evaltool.configs import build_dataclass
from evaltool.errors import ConfigError, RegistryError

T = TypeVar("T")

#: the metadata key of a config field that names a component (see :func:`component`)
REGISTRY_KEY = "evaltool.registry"


class Registry(Generic[T]):
    """Maps names to components of one kind (metrics, distance providers, readers, ...).

    ``base``: the type every component must have (a class registry: subclasses of ``base``; otherwise
    instances of it); ``None`` for registries of plain functions."""

    def __init__(self, kind: str, base: type | None = None):
        self.kind = kind
        self.base = base
        self._items: dict[str, T] = {}

    def register(self, name: str | None = None) -> Callable[[T], T]:
        """Decorator: ``@REGISTRY.register("name")`` (default: the object's ``__name__``)."""

        def decorator(obj: T) -> T:
            key = name or getattr(obj, "name", None) or getattr(obj, "__name__", None)
            if not key:
                raise RegistryError(f"cannot register an unnamed {self.kind}")
            self.add(key, obj)
            return obj

        return decorator

    def add(self, name: str, obj: T) -> None:
        if name in self._items:
            raise RegistryError(f"duplicate {self.kind} name {name!r}: already registered as {self._items[name]!r}")
        self._check_type(name, obj)
        self._items[name] = obj

    def _check_type(self, name: str, obj: object) -> None:
        if self.base is None:
            return
        ok = issubclass(obj, self.base) if isinstance(obj, type) else isinstance(obj, self.base)
        if not ok:
            raise RegistryError(f"cannot register {name!r} as a {self.kind}: {obj!r} is not a "
                                f"{self.base.__name__}{' subclass' if isinstance(obj, type) else ''}")

    def get(self, name: str) -> T:
        try:
            return self._items[name]
        except KeyError:
            raise RegistryError(self.unknown_message(name)) from None

    def unknown_message(self, name: object) -> str:
        """``unknown <kind> 'x'; valid names: ...; did you mean 'y'?``"""
        valid = ", ".join(sorted(self._items)) or "(none registered)"
        close = difflib.get_close_matches(name, list(self._items), n=1) if isinstance(name, str) else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return f"unknown {self.kind} {name!r}; valid names: {valid}{hint}"

    def spec(self, name: str, config: Any = None, *, where: str) -> ComponentSpec:
        """Component ``name`` with its settings: ``config`` (its ``Config``, a mapping validated against
        it, or ``None`` for the defaults) coerced; ``where`` is the settings' dotted key for errors."""
        obj = self.get(name)
        config_cls = getattr(obj, "Config", None)
        if config_cls is None:
            if config is not None:
                raise ConfigError(f"{self.kind} {name!r} takes no settings ({where})")
            return ComponentSpec(self.kind, name, obj, None)
        return ComponentSpec(self.kind, name, obj, coerce_config(config_cls, config, where=where))

    def names(self) -> list[str]:
        return sorted(self._items)

    def items(self) -> list[tuple[str, T]]:
        return sorted(self._items.items())

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._items))

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {self.names()})"


@dataclass(frozen=True)
class ComponentSpec:
    """A resolved component: its registry's kind, its name, the registered object and its settings
    (its ``Config`` instance; ``None`` for a component without settings)."""

    kind: str
    name: str
    obj: Any
    config: Any

    def build(self) -> Any:
        """The component: ``obj(config)``, or ``obj()`` without settings."""
        return self.obj() if self.config is None else self.obj(self.config)


def coerce_config(config_cls: type, config: Any, *, where: str) -> Any:
    """``config`` as a ``config_cls`` instance: itself when it is one, else built from the mapping
    (``None``: the defaults), every key and type checked (errors name ``where``)."""
    return config if isinstance(config, config_cls) else build_dataclass(config_cls, config, where=where)


def component(registry: Registry, default: str) -> Any:
    """A config field naming a component of ``registry`` (its default ``default``): tables and run
    configs resolve it there, so a newly registered component is accepted everywhere at once."""
    return dataclasses.field(default=default, metadata={REGISTRY_KEY: registry})


def field_registry(config_cls: type, name: str) -> Registry | None:
    """The registry that resolves field ``name`` of the config dataclass ``config_cls`` (``None``:
    not a component field)."""
    for f in dataclasses.fields(config_cls):
        if f.name == name:
            return f.metadata.get(REGISTRY_KEY)
    return None


def check_components(config: Any) -> None:
    """Every component field of the config dataclass instance names a registered component."""
    for f in dataclasses.fields(config):
        registry = f.metadata.get(REGISTRY_KEY)
        if registry is not None:
            registry.get(getattr(config, f.name))
