"""evaltool: offline evaluation and ablation toolkit for vision-language navigation.

Layers: imports only go downwards, in the order of the import-linter contract in pyproject.toml
(``make test`` checks it); docs/architecture.md describes each layer.
"""

__version__ = "0.1.0"

#: the top-level API (evaltool/api.py, docs/api.md), imported on first use so ``import evaltool`` stays light
_API = {
    "score_files": "evaltool.api",
    "load_run": "evaltool.api",
    "compare": "evaltool.api",
    "Run": "evaltool.api",
    "score": "evaltool.scoring",
    "ScoreOptions": "evaltool.scoring",
}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'evaltool' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
