"""Install extras: which optional packages each feature needs, and the one-line hint when one is missing.

The base install (numpy, scipy, PyYAML, tqdm) scores, reports and lists datasets. Everything else is an
extra of ``pyproject.toml``; the CLI calls :func:`require` before a command that needs one, and
:func:`missing_extra` turns a ``ModuleNotFoundError`` of an optional package raised anywhere later into
the same one line (``MissingExtraError``: exit status 2, no traceback).
"""

from __future__ import annotations

import importlib.util

from evaltool.errors import MissingExtraError

#: extra -> importable modules it provides (what :func:`require` checks)
EXTRAS: dict[str, tuple[str, ...]] = {
    "sim": ("open3d", "trimesh", "shapely", "PIL", "mapbox_earcut", "cv2"),
    "logs": ("mcap", "mcap_ros2", "mcap_protobuf", "foxglove_schemas_protobuf", "google.protobuf", "rosbags", "cv2"),
    "models": ("torch",),
    "reports": ("matplotlib",),
    "ray": ("ray",),
}

#: top-level module -> the extra to name when it is missing (the first extra that provides it)
MODULE_EXTRA: dict[str, str] = {}
for _extra, _modules in EXTRAS.items():
    for _m in _modules:
        MODULE_EXTRA.setdefault(_m.split(".")[0], _extra)


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a missing parent package of a dotted name
        return False


def hint(extra: str, feature: str, missing: list[str] | tuple[str, ...] = ()) -> str:
    what = f" (missing: {', '.join(missing)})" if missing else ""
    return f"{feature} needs the [{extra}] extra{what}: pip install 'vln-evaltool[{extra}]'"


def require(extra: str, feature: str) -> None:
    """Raise :class:`MissingExtraError` naming the install command if ``extra``'s packages are missing."""
    if extra not in EXTRAS:
        raise KeyError(f"unknown extra {extra!r}")
    missing = [m for m in EXTRAS[extra] if not _installed(m)]
    if missing:
        raise MissingExtraError(hint(extra, feature, missing))


def missing_extra(exc: ModuleNotFoundError, feature: str) -> MissingExtraError | None:
    """The one-line error for a ``ModuleNotFoundError`` of an optional package; ``None`` for any other."""
    name = exc.name or ""
    extra = MODULE_EXTRA.get(name.split(".")[0])
    if extra is None:
        return None
    return MissingExtraError(hint(extra, feature, [name]))
