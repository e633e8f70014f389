"""Open-loop replay of one episode log with one strategy: the strategy's episode loop
(:class:`~evaltool.agent.loop.EpisodeLoop`, as ``evaltool run`` builds it) driven by the logged frames.

The agent's path is the logged one. Every logged frame (depth + pose) updates a fresh obstacle map M_G;
at each logged decision (step s) the loop's decision step runs on the map as it stood at s (query,
trigger, segmenter and M_S, candidate set, decision maker), and the choice is compared with the logged
one; the logged choice (not the replayed one) is then marked visited, as the original run did, so the
next decision sees the same map.
Between two decisions the maker's execution-feedback stop test runs after every logged step, as in the
closed loop. A log with no decisions (an imported robot log) is replayed with every frame as a decision
point and no agreement.

Choices of ours: a decision *agrees by candidate* when the replayed candidate has
the logged id and lies within ``agreement_radius`` of the logged target (ids are only meaningful when the
candidate sets match), and *agrees by target* when the replayed target is within ``agreement_radius`` of
the logged one whatever its id; a logged stop agrees with a replayed stop (by the decision or by the
stop test at the decision's step); a logged "no choice" agrees with a replayed "no choice". The first
divergence is the first decision that does not agree by target (or an earlier replayed stop).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from evaltool.agent.loop import EpisodeLoop, LoopStep
from evaltool.agent.policy import EpisodeHooks
from evaltool.agent.truth import LoggedFrames
from evaltool.errors import ConfigError
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader
from evaltool.logs.truth import log_ground_truth
from evaltool.metrics import perception as PM
from evaltool.replay.env import CostMeter
from evaltool.replay.logged import (
    LogFrameStream,
    LoggedAgent,
    frame_cutoff,
    logged_candidates,
    plane,
    scene_truth,
    truth_track,
)
from evaltool.replay.sources import ReplaySource
from evaltool.replay.strategy import Strategy
from evaltool.sim.presets import get_preset

#: what every replay table says about its numbers
OPEN_LOOP_NOTE = ("open loop: the path, frames and decision steps are the logged run's; agreement, triggers, "
                  "segmentation and P/R are the strategy's at those steps, not a closed-loop result")


@dataclass(frozen=True)
class ReplayOptions:
    """How a replay is scored; the same for every strategy of one comparison.

    Attributes:
        agreement_radius: a replayed target within this plane distance (m) of the logged target agrees.
        min_pixels: an object counts as visible in the truth with at least this many pixels (count, at
            the depth image's resolution).
        recover: read truncated or damaged logs up to the damage (as ``evaltool import --recover``).
        scenes_root: where scenes are found for a privileged decision maker's goal distance; ``None``:
            the run folder's manifest (``dataset.scenes_root``).
        preset: simulator preset name for the map settings (agent height and radius, depth range);
            ``None``: the run's manifest, else ``r2r``.
    """

    agreement_radius: float = 0.5
    min_pixels: int = 100
    recover: bool = False
    scenes_root: str | None = None
    preset: str | None = None

    def __post_init__(self):
        if not self.agreement_radius > 0:
            raise ConfigError(f"agreement_radius = {self.agreement_radius!r}: expected > 0 m")
        if self.min_pixels < 1:
            raise ConfigError(f"min_pixels = {self.min_pixels!r}: expected >= 1 pixels")
        if self.preset is not None:
            get_preset(self.preset)


#: a replayed candidate set is "close" to the logged one when ids match and positions lie within this (m)
CLOSE_CANDIDATES_M = 0.1


def _same_set(replayed: list, logged: list[dict]) -> tuple[bool, bool]:
    """(identical: same ids and positions to 1e-6 m, close: same ids and positions within CLOSE_CANDIDATES_M)."""
    if len(replayed) != len(logged):
        return False, False
    got = {int(c.id): np.asarray(c.position, dtype=float) for c in replayed}
    want = {int(c["id"]): np.asarray(c["position"], dtype=float) for c in logged}
    if set(got) != set(want):
        return False, False
    d = max((float(np.linalg.norm(got[k] - want[k])) for k in got), default=0.0)
    return d <= 1e-6, d <= CLOSE_CANDIDATES_M


def _agrees(logged: dict, chosen, stop: bool, radius: float) -> tuple[bool, bool]:
    """(agrees by candidate, agrees by target) of one replayed decision with the logged one."""
    if logged.get("stop"):
        return stop, stop
    if stop:
        return False, False
    target, cid = logged.get("target"), logged.get("candidate_id")
    if cid is None:
        return chosen is None, chosen is None
    if chosen is None:
        return False, False
    if target is None:  # a log without targets: only the id can be compared
        return chosen.id == cid, chosen.id == cid
    d = float(np.linalg.norm(plane(chosen.position) - plane(target)))
    by_target = d <= radius
    return by_target and chosen.id == logged["candidate_id"], by_target


class _Driver:
    """Drives the strategy's episode loop over the logged frames (module docstring) and keeps what the
    replay compares: agreement with the logged decisions, candidate sets and trigger evaluations, and
    the per-decision trigger records the P/R is computed from."""

    def __init__(self, ep: EpisodeLoop, agent: LoggedAgent, frames: LogFrameStream, reader, steps: dict[int, dict],
                 truth, options: ReplayOptions, meter: CostMeter):
        self.ep, self.agent, self.frames, self.steps = ep, agent, frames, steps
        self.truth, self.options, self.meter = truth, options, meter
        self.hooks = EpisodeHooks()  # the loop's records come back in its LoopStep
        self.logged_trig = {int(m["decision"]): m for _, m in reader.messages(S.TRIGGER.topic) if m.get("decision") is not None}
        self.logged_cands = logged_candidates(reader)
        self.records: dict[int, dict] = {}
        #: per evaluated decision with truth: its trigger record (fired, relevant, prompted), the loop's or
        #: the truth track's, scored by evaltool.metrics.perception
        self.scored: list[dict] = []
        self.trig = {"compared": 0, "same": 0}
        self.cands = {"compared": 0, "same": 0, "close": 0}
        self.evaluated = self.decided = self.agree_c = self.agree_t = 0
        self.first_div: dict[str, Any] | None = None
        self.early_stop: int | None = None

    def run(self, logged: list[dict], notes: list[str]) -> None:
        """Every logged decision (or, without any, every logged frame) as a decision point, in order."""
        points = [(i, int(d["step_index"]), d) for i, d in enumerate(logged)]
        if not points:
            notes.append("the log has no decisions: every frame is a decision point, no agreement")
            for step in sorted(self.steps):
                self.point(step, step, None, None)
        last_step, prev_step = (max(self.steps) if self.steps else -1), None
        for index, step, d in points:
            if step > last_step:
                notes.append(f"decision {index} at step {step} is past the last logged step {last_step}: not replayed")
                break
            self.point(index, step, d, prev_step)
            prev_step = step
        self.frames.rest()

    def point(self, index: int, step: int, logged_d: dict | None, prev_step: int | None) -> None:
        """One decision point: the stop test after each logged action since the last one, then the
        loop's decision on the frames up to ``step``; the logged choice is marked visited."""
        ep = self.ep
        stop_here = None
        if ep.decides and logged_d is not None and prev_step is not None:
            stop_here = self._stop_test(index, prev_step, step)
        self.frames.upto(step)
        if step not in self.steps:
            return
        self.evaluated += 1
        self.agent.at(step)
        chosen, stop = None, False
        if stop_here is not None:  # the strategy stops here (or earlier): no perception, no decision
            stop = True
            if stop_here < step and self.early_stop is None:
                self.early_stop = stop_here
        else:
            s = ep.decide(self.hooks, index=index, meter=self.meter)
            self._perceived(s, step)
            if logged_d is not None and self.logged_cands.get(step):
                same, close = _same_set(s.candidates, self.logged_cands[step].pop(0))
                self.cands["compared"] += 1
                self.cands["same"] += same
                self.cands["close"] += close
            if s.decision is not None:
                stop, chosen = bool(s.decision.stop), s.chosen
        if ep.decides and logged_d is not None:
            self._agreement(index, step, logged_d, chosen, stop, stop_here)
        if logged_d is not None and logged_d.get("target") is not None:
            ep.omap.mark_visited(plane(logged_d["target"]))  # the logged run went there

    def _stop_test(self, index: int, prev_step: int, step: int) -> int | None:
        """The first logged step after ``prev_step`` (up to ``step``) where the maker's stop test stops."""
        for s in range(prev_step + 1, step + 1):  # the execution feedback after each logged action
            if s not in self.steps:
                continue
            self.frames.upto(s)
            self.agent.at(s)
            with self.meter.measure("decision_maker.check_stop"):
                reason = self.ep.check_stop(index)
            if reason:
                return s
        return None

    def _perceived(self, s: LoopStep, step: int) -> None:
        """Keep the loop's perception record, its trigger record for P/R (from the truth track where the
        record has no instance truth) and its comparison with the logged trigger evaluation."""
        rec = s.record
        if rec is not None and rec["relevant"] is not None:
            self.scored.append(rec)
        else:
            f = self.truth.at(step) if self.truth is not None else None
            if f is not None:
                fired, query = (False, s.query) if rec is None else (rec["fired"], tuple(rec["query"]))
                self.scored.append(PM.track_record(f, fired, query, self.options.min_pixels))
        if rec is None:
            return
        self.records[s.index] = rec
        lt = self.logged_trig.get(s.index)
        if lt is not None:
            self.trig["compared"] += 1
            self.trig["same"] += (bool(lt["fired"]) == rec["fired"] and list(lt["query"]) == list(rec["query"])
                                  and lt.get("relevant") == rec["relevant"])

    def _agreement(self, index: int, step: int, logged_d: dict, chosen, stop: bool, stop_here: int | None) -> None:
        self.decided += 1
        by_c, by_t = _agrees(logged_d, chosen, stop, self.options.agreement_radius)
        self.agree_c += by_c
        self.agree_t += by_t
        if not by_t and self.first_div is None:
            self.first_div = {"index": index, "step": step,
                              "logged": "stop" if logged_d.get("stop") else logged_d.get("candidate_id"),
                              "replayed": "stop" if stop else (None if chosen is None else chosen.id),
                              **({"early_stop_step": stop_here} if stop_here is not None and stop_here < step else {})}

    def agreement(self, any_logged: bool) -> dict[str, Any] | None:
        """The row's ``agreement`` (``None`` without decisions or without logged ones)."""
        if not self.ep.decides or not any_logged:
            return None
        n = self.decided
        return {"by_candidate": self.agree_c, "by_target": self.agree_t, "decisions": n,
                "share_by_candidate": self.agree_c / n if n else None, "share_by_target": self.agree_t / n if n else None,
                "first_divergence": self.first_div, "early_stop_step": self.early_stop}

    def triggers(self, block: dict | None) -> dict[str, Any]:
        """The row's ``triggers``: from the loop's records (``block``, its ``perception`` block) where every
        decision has instance truth (both definitions), else from the scored records (the paper's
        definition; the truth track's where the record has no instance truth)."""
        truth = self.truth
        if block is not None and all(d.get("relevant") is not None for d in block["decisions"]):
            return {**PM.trigger_row(PM.record_counts(block["decisions"])), "definition": "loop record (instance images)"}
        counts = PM.record_counts(self.scored, with_truth=truth is not None, per_decision=False)
        definition = None if truth is None else ("loop record (instance images)" if any(
            r["relevant"] is not None for r in self.records.values()) else f"truth track ({truth.source}), >= {self.options.min_pixels} px")
        return {**PM.trigger_row(counts), "definition": definition}


def _truth_handle(policy, strategy: Strategy, reader, src: ReplaySource, options: ReplayOptions, episode, preset,
                  truth, cache: dict | None, row: dict[str, Any]):
    """Privileged: the ground-truth handle the strategy's privileged components get (the scene's for a
    privileged decision maker, else the log's own truth), after checking that the log has what each
    needs (:meth:`~evaltool.agent.sparsenav.SparseNavPolicy.needs_truth`); ``None`` where none needs it
    and the log has no truth."""
    needs = policy.needs_truth(decisions=strategy.config.decisions)
    log_needs = needs["instructions"] + needs["instances"]
    handle = None
    if needs["scene"]:
        root = options.scenes_root or src.scenes_root
        if not root:
            raise ConfigError(f"privileged component(s) {', '.join(needs['scene'])} need the episode's ground truth (the scene): "
                              "replay a run folder whose manifest names dataset.scenes_root, or give --scenes-root")
        handle = scene_truth(episode, preset, root, cache)
        row["privileged_truth"] = f"scene {episode.scene_id} under {root} (objects, geodesic goal distance)"
    elif truth is not None and truth.source == "log":
        handle = log_ground_truth(truth, episode)  # the objects the log saw, the gold sub-instructions
    if log_needs and handle is None or needs["instances"] and S.TRUTH_INSTANCES.topic not in reader.topics():
        raise ConfigError(f"privileged component(s) {', '.join(log_needs)} need the log's ground truth (a --record log "
                          "with /truth/objects and /truth/instances); this log has none")
    return handle


def replay_episode(src: ReplaySource, strategy: Strategy, options: ReplayOptions, cache: dict | None = None) -> dict[str, Any]:
    """One (log, strategy) replay as a JSON-ready row (see docs/replay.md for the fields); ``cache`` keeps
    scenes and navigable maps across episodes of one scene (privileged components only)."""
    t0 = time.perf_counter()
    policy = strategy.policy
    row: dict[str, Any] = {"log": str(src.log), "strategy": strategy.label, "status": "ok", "error": None, "notes": []}
    meter = CostMeter()
    with EpisodeLogReader(src.log, recover=options.recover) as reader:
        episode = reader.episode()
        row["episode_id"] = episode.episode_id
        steps = {int(s["step_index"]): s for s in reader.steps()}
        logged = reader.decisions()
        preset, note = _preset(src, options)
        if note:
            row["notes"].append(note)
        frame_steps = {S.from_foxglove_time(s["timestamp"]): k for k, s in steps.items()}  # a sidecar may give t_ns
        truth = truth_track(reader, src, frame_steps)
        row["truth"] = None if truth is None else truth.source
        if truth is None:
            row["notes"].append("no truth: the log has no /truth/visibility and no <log>.truth.json sidecar; "
                                "trigger P/R needs annotated truth (docs/replay.md)")
        handle = _truth_handle(policy, strategy, reader, src, options, episode, preset, truth, cache, row)
        agent = LoggedAgent(episode, preset, steps)
        ep = policy.start_episode(agent, handle, decisions=strategy.config.decisions)  # as the closed loop builds it
        if ep.decides and ep.recognizer is None and policy.reads_sightings:
            row["notes"].append("frame recognition: no sightings in an open-loop replay (the log holds no instance image "
                                "at the poses of E_t); this maker's decisions may differ from a closed-loop run's")
        instances = ep.grounding is not None and S.TRUTH_INSTANCES.topic in reader.topics()
        feed = LoggedFrames()  # the instance images reach the loop's privileged parts only through the handle
        if handle is not None:
            handle.set_frames(feed)
        frames = LogFrameStream(reader.observations(decode_rgb=bool(policy.needs_rgb), instances=instances),
                              lambda f: ep.observe(feed.feed(f)), meter, frame_cutoff(reader, frame_steps))
        driver = _Driver(ep, agent, frames, reader, steps, truth, options, meter)
        driver.run(logged, row["notes"])
        row.update(_row(driver, reader, steps, logged, meter))
        if reader.damage:
            last = max(steps) if steps else None
            row["truncated"] = {"damage": reader.damage, "last_step": last, "frames": frames.count,
                                "frames_without_pose": frames.dropped, "decisions": len(logged)}
            row["notes"].append(f"truncated log: replayed up to step {last} ({frames.count} frames, {len(logged)} decisions; "
                                f"{frames.dropped} frames past the last pose unused); {reader.damage}")
        block = row["perception_block"]
        if block is not None:  # the closed loop's perception metrics, from the loop's own records
            row["memory"] = _memory(episode.episode_id, block)
        row["triggers"] = driver.triggers(block)
    row["seconds"] = time.perf_counter() - t0
    row["frames_per_s"] = row["frames"] / row["seconds"] if row["seconds"] > 0 else None
    return row


def _row(driver: _Driver, reader, steps: dict, logged: list, meter: CostMeter) -> dict[str, Any]:
    """The row's replay fields (docs/replay.md); ``triggers`` is filled in last (:meth:`_Driver.triggers`)."""
    ep, g = driver.ep, driver.ep.grounding
    logged_trig = driver.logged_trig
    return {
        "frames": driver.frames.count, "steps": len(steps), "decisions_logged": len(logged),
        "decisions_replayed": driver.evaluated, "candidate_sets": dict(driver.cands),
        "agreement": driver.agreement(bool(logged)),
        "triggers": None,
        "segmentation": ({"calls": 0, "pixels": 0, "seconds": 0.0} if g is None else
                         {"calls": g.calls, "pixels": g.pixels, "seconds": g.seconds}),
        "logged": {"triggers_compared": driver.trig["compared"], "triggers_same": driver.trig["same"],
                   "triggers_fired": sum(bool(m.get("fired")) for m in logged_trig.values()),
                   "segmentation_calls": len(reader.messages(S.SEGMENTATION.topic))},
        "perception": [{k: r[k] for k in ("decision", "step", "fired", "reason", "query", "active", "visible", "relevant",
                                          "segments", "updated", "pixels")} for r in driver.records.values()],
        "perception_block": None if g is None else g.summary(),
        "progress": {"active": ep.state.progress.active, "sub_goals": len(ep.task.sub_goals)},
        "loop_stats": dict(ep.stats),
        "cost": meter.summary(),
    }


def _memory(episode_id, block: dict) -> dict[str, Any]:
    """The row's ``memory``: the localization metrics of the loop's own records and M_S's size."""
    m = PM.episode_metrics(PM.from_block(episode_id, block))
    out = {k: m[k] for k in ("localization_error_mean", "localization_error_median", "matched_entries",
                             "unmatched_entries", "queried_landmarks", "never_localized_share")}
    out.update(entries=len(block["landmarks"]), skips=block["skips"])
    return out


def _preset(src: ReplaySource, options: ReplayOptions):
    name = options.preset or src.preset
    return get_preset(name or "r2r"), ("" if name else "map settings: preset r2r (the log names no preset)")
