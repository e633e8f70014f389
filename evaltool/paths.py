"""Default locations, independent of where evaltool is installed (a checkout, a wheel, site-packages).

- Benchmark manifests ship inside the package (``evaltool/datasets/manifests/*.yaml``, package data);
  ``--manifests DIR`` points at others.
- Built datasets (scenes, episode and gt files) are a cache: ``--out`` / ``datasets_root`` >
  ``<manifests>/build`` for an explicitly given manifest folder > ``$EVALTOOL_DATASETS`` >
  ``$XDG_CACHE_HOME/evaltool/datasets`` (``~/.cache/evaltool/datasets`` when ``XDG_CACHE_HOME`` is unset).
  The checkout's Makefile sets ``EVALTOOL_DATASETS`` to its git-ignored ``datasets/build``.
- Run folders default to ``runs/...`` under the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path

from evaltool.errors import ConfigError

#: environment variable that overrides the default root of built datasets
DATASETS_ENV = "EVALTOOL_DATASETS"
#: the benchmark manifests shipped with the package
PACKAGED_MANIFESTS = Path(__file__).resolve().parent / "datasets" / "manifests"


def cache_dir() -> Path:
    """evaltool's user cache directory: ``$XDG_CACHE_HOME/evaltool`` (default ``~/.cache/evaltool``)."""
    base = os.environ.get("XDG_CACHE_HOME")
    # the XDG spec ignores a relative XDG_CACHE_HOME
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".cache"
    return root / "evaltool"


def manifest_dir(explicit: str | Path | None = None) -> Path:
    """The folder of benchmark manifests: ``explicit`` if given (it must be a folder), else the packaged ones."""
    if not explicit:
        return PACKAGED_MANIFESTS
    path = Path(explicit).expanduser()
    if not path.exists():
        raise ConfigError("the manifest folder does not exist", path=path)
    if not path.is_dir():
        raise ConfigError("the manifest folder is a file; give the folder of benchmark manifests (*.yaml)", path=path)
    return path


def datasets_root(explicit: str | Path | None = None, *, manifests: str | Path | None = None) -> Path:
    """Where built datasets live (module docstring for the order of precedence); refuses a non-folder."""
    if explicit:
        path, source = Path(explicit).expanduser(), "the datasets root"
    elif manifests:
        path, source = Path(manifests).expanduser() / "build", "the datasets root (<manifests>/build)"
    elif os.environ.get(DATASETS_ENV):
        path, source = Path(os.environ[DATASETS_ENV]).expanduser(), f"the datasets root (${DATASETS_ENV})"
    else:
        path, source = cache_dir() / "datasets", "the datasets root (user cache)"
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{source} is not a folder", path=path)
    return path


def source_checkout() -> Path | None:
    """The source checkout evaltool is imported from (an editable install), or ``None`` (an installed wheel)."""
    root = Path(__file__).resolve().parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / ".git").exists() else None
