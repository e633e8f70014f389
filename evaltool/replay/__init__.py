"""Open-loop replay of logged observation streams (no simulator): ``evaltool replay``.

:func:`replay_logs` re-runs the planner of one or more strategies (:func:`load_strategy`) over episode
logs; :func:`format_replay` makes the comparison table. ``ReplayEnv`` steps through one log's frames.
"""

from evaltool.replay.env import CostMeter, ReplayEnv
from evaltool.replay.open_loop import ReplayOptions, replay_episode
from evaltool.replay.report import format_replay
from evaltool.replay.run import ReplayResult, replay_logs
from evaltool.replay.strategy import Strategy, load_strategy, strategy_from_mapping

__all__ = ["CostMeter", "ReplayEnv", "ReplayOptions", "ReplayResult", "Strategy", "format_replay", "load_strategy",
           "replay_episode", "replay_logs", "strategy_from_mapping"]
