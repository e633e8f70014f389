"""Argument types shared by the commands (argparse ``type=`` callables)."""

from __future__ import annotations

import argparse


def count(text: str, *, allow_all: bool = False) -> int | None:
    """A count >= 1 (or ``all`` -> ``None`` where ``allow_all``), else argparse's one-line error."""
    if allow_all and text == "all":
        return None
    expected = "a count >= 1 or 'all'" if allow_all else "a count >= 1"
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return n


def count_or_all(text: str) -> int | None:
    """:func:`count` that also takes ``all`` (``None``: every one)."""
    return count(text, allow_all=True)
