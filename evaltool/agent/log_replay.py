"""``log-replay``: a decision maker that re-issues the decisions an earlier run logged.

It reads ``/agent/decision`` of ``<log_dir>/<episode_id>.mcap`` (a run recorded with ``--record``) and
answers decision k with the logged decision k: the same candidate id, or stop. A stop the original
maker asked for between decisions (execution feedback) is re-issued at the logged step. With the
same benchmark, preset and config the simulator is deterministic, so a replay reproduces the run's
trajectories exactly without calling the original decision maker again (a VLM run is paid for once);
where the offered candidates differ from the logged choice, the replay has diverged and says where.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from evaltool.agent.decision import DECISION_MAKERS, Decision, DecisionContext, DecisionMaker
from evaltool.errors import ConfigError, LogError
from evaltool.logs.reader import EpisodeLogReader


@dataclass(frozen=True)
class LogReplayConfig:
    """Attributes:
    log_dir: folder of episode logs ``<episode_id>.mcap`` (a run folder's ``episodes/``).
    """

    log_dir: str = ""

    def __post_init__(self):
        if not self.log_dir:
            raise ConfigError("decision maker log-replay needs decision_maker_config.log_dir (a folder of episode logs)")


@DECISION_MAKERS.register("log-replay")
class LogReplayDecisionMaker(DecisionMaker):
    name = "log-replay"
    Config = LogReplayConfig
    privileged = False
    stand_ins = ("decision maker: log replay (re-issues the decisions an earlier run logged; "
                 "policy_config.decision_maker_config.log_dir names the logs)",)

    def reset(self, task) -> None:
        path = Path(self.config.log_dir) / f"{task.episode_id}.mcap"
        if not path.is_file():
            raise LogError(f"no episode log to replay for episode {task.episode_id}", path=path)
        with EpisodeLogReader(path) as reader:
            self._logged = reader.decisions()
        self._path = path

    def _logged_at(self, index: int) -> dict | None:
        return self._logged[index] if index < len(self._logged) else None

    def decide(self, ctx: DecisionContext) -> Decision:
        d = self._logged_at(ctx.index)
        if d is None:
            raise LogError(f"replay diverged: decision {ctx.index} at step {ctx.step}, the log holds {len(self._logged)}",
                           path=self._path)
        if d["step_index"] != ctx.step:
            raise LogError(f"replay diverged: decision {ctx.index} logged at step {d['step_index']}, replayed at step {ctx.step}",
                           path=self._path)
        if d["stop"]:
            return Decision(None, stop=True, rationale=f"replayed: {d['rationale']}")
        cid = d["candidate_id"]
        if cid is not None and all(c.id != cid for c in ctx.candidates):
            offered = ", ".join(str(c.id) for c in ctx.candidates) or "none"
            raise LogError(f"replay diverged: decision {ctx.index} chose candidate {cid}, offered now: {offered}", path=self._path)
        return Decision(cid, rationale=f"replayed: {d['rationale']}", subinstruction_complete=bool(d.get("subinstruction_complete")))

    def check_stop(self, ctx: DecisionContext) -> str | None:
        d = self._logged_at(ctx.index)
        if d is not None and d["stop"] and d["step_index"] == ctx.step and not d.get("candidate_id"):
            return f"replayed: {d['rationale']}"
        return None
