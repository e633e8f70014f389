"""Open-loop replay of logged observation streams (no simulator)."""

from evaltool.replay.env import CostMeter, ReplayEnv

__all__ = ["CostMeter", "ReplayEnv"]
