"""Discrete actions, with VLN-CE's integer ids (gt files use 0 STOP, 1 FORWARD, 2 LEFT, 3 RIGHT)."""

from __future__ import annotations

from enum import IntEnum


class Action(IntEnum):
    STOP = 0
    FORWARD = 1
    LEFT = 2
    RIGHT = 3
    LOOK_UP = 4
    LOOK_DOWN = 5
