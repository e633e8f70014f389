"""Open-loop replay of one episode log with one strategy: the planner re-run on the logged frames.

The agent's path is the logged one. Every logged frame (depth + pose) updates a fresh obstacle map M_G;
at each logged decision (step s) the strategy's candidate set is built on the map as it stood at s, its
decision maker chooses, and the choice is compared with the logged one; the logged choice (not the
replayed one) is then marked visited, as the original run did, so the next decision sees the same map.
Between two decisions the maker's execution-feedback stop test runs after every logged step, as in the
closed loop. A log with no decisions (an imported robot log) is replayed with every frame as a decision
point and no agreement.

Choices where the issue is silent (ours): a decision *agrees by candidate* when the replayed candidate has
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

from evaltool.errors import ConfigError, GeometryError
from evaltool.replay.env import CostMeter
from evaltool.replay.sources import ReplaySource
from evaltool.replay.strategy import Strategy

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
    min_pixels: int = 50
    recover: bool = False
    scenes_root: str | None = None
    preset: str | None = None

    def __post_init__(self):
        if not self.agreement_radius > 0:
            raise ConfigError(f"agreement_radius = {self.agreement_radius!r}: expected > 0 m")
        if self.min_pixels < 1:
            raise ConfigError(f"min_pixels = {self.min_pixels!r}: expected >= 1 pixels")
        if self.preset is not None:
            from evaltool.sim.presets import get_preset

            get_preset(self.preset)


class _GoalDistance:
    """Privileged: geodesic distance to the episode's goal on the scene's navigable map (the stand-in an
    oracle decision maker needs; the replay itself never steps a simulator)."""

    privileged = True

    def __init__(self, episode, preset, scenes_root: str, cache: dict | None = None):
        from evaltool.scenes.resolve import open_scene
        from evaltool.sim.navigable import compute_navigable_map

        if not episode.goals:
            raise ConfigError("the log's episode has no goal: a privileged decision maker cannot run on it")
        start = np.asarray(episode.start_position, dtype=float)
        key = (episode.scene_id, str(scenes_root), preset.name)
        cache = {} if cache is None else cache
        navmap = cache.get(key)
        if navmap is None or not bool(navmap.is_navigable(start)):
            navmap = compute_navigable_map(open_scene(episode.scene_id, scenes_root), preset.agent_radius,
                                           preset.agent_height, start=start)
            cache[key] = navmap
        self.navmap = navmap
        self.goals = episode.goal_positions

    def __call__(self, points) -> np.ndarray:
        from evaltool.sim.geodesic import distances_to_goal

        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.min(np.stack([distances_to_goal(self.navmap, pts, g) for g in self.goals]), axis=0)


def _plane(position) -> np.ndarray:
    from evaltool.data.pose import habitat_to_plane

    return habitat_to_plane(np.asarray(position, dtype=float).reshape(3))


def _preset(src: ReplaySource, options: ReplayOptions):
    from evaltool.sim.presets import get_preset

    name = options.preset or src.preset
    return get_preset(name or "r2r"), ("" if name else "map settings: preset r2r (the log names no preset)")


def _truth(reader, src: ReplaySource, frame_steps: dict[int, int]):
    from evaltool.logs.truth import load_sidecar

    track = reader.visibility_truth()
    if track is None and src.sidecar is not None:
        track = load_sidecar(src.sidecar, steps=frame_steps)
    return track


class _Frames:
    """The log's frames in order; :meth:`upto` integrates every frame at or before a step into M_G.

    Frames logged after ``cutoff_ns`` (a damaged log's last pose) are not used: their pose would be a
    stale one; they are counted in ``dropped``.
    """

    def __init__(self, it, omap, meter: CostMeter, cutoff_ns: int | None = None):
        self._it, self._omap, self._meter = it, omap, meter
        self._cutoff = cutoff_ns
        self.count = self.dropped = 0
        self.last = None
        self._next = self._pull()

    def _pull(self):
        for obs in self._it:
            if self._cutoff is not None and obs.timestamp_ns > self._cutoff:
                self.dropped += 1
                continue
            return obs
        return None

    def upto(self, step: int) -> None:
        while self._next is not None and self._next.extras.get("step_index", -1) <= step:
            obs = self._next
            with self._meter.measure("geometry.map_update", pixels=int(obs.depth.size)):
                self._omap.update(obs)
            self.last = obs
            self.count += 1
            self._next = self._pull()

    def rest(self) -> None:
        self.upto(1 << 62)


def _agrees(logged: dict, chosen, stop: bool, radius: float) -> tuple[bool, bool]:
    """(agrees by candidate, agrees by target) of one replayed decision with the logged one."""
    if logged.get("stop"):
        return stop, stop
    if stop:
        return False, False
    target = logged.get("target")
    if target is None or logged.get("candidate_id") is None:
        return chosen is None, chosen is None
    if chosen is None:
        return False, False
    d = float(np.linalg.norm(_plane(chosen.position) - _plane(target)))
    by_target = d <= radius
    return by_target and chosen.id == logged["candidate_id"], by_target


def _logged_candidates(reader) -> dict[int, list[list[dict]]]:
    from evaltool.logs import schemas as S

    out: dict[int, list[list[dict]]] = {}
    for _, m in reader.messages(S.CANDIDATES.topic):
        out.setdefault(int(m["step_index"]), []).append(m["candidates"])
    return out


def _same_set(replayed: list, logged: list[dict]) -> bool:
    if len(replayed) != len(logged):
        return False
    got = sorted((int(c.id), *np.round(c.position, 6)) for c in replayed)
    want = sorted((int(c["id"]), *np.round(np.asarray(c["position"], dtype=float), 6)) for c in logged)
    return got == want


def replay_episode(src: ReplaySource, strategy: Strategy, options: ReplayOptions, cache: dict | None = None) -> dict[str, Any]:
    """One (log, strategy) replay as a JSON-ready row (see docs/replay.md for the fields); ``cache`` keeps
    navigable maps across episodes of one scene."""
    from evaltool.agent.decision import DECISION_MAKERS, DecisionContext
    from evaltool.geometry.candidates import CandidateIds, generate_candidates
    from evaltool.geometry.obstacle_map import ObstacleMap
    from evaltool.logs.reader import EpisodeLogReader

    t0 = time.perf_counter()
    cfg = strategy.sparsenav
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
        omap = ObstacleMap(strategy.policy.map_config(preset))
        cutoff = None
        if reader.damage:  # frames past the last surviving pose would get a stale one
            from evaltool.logs import schemas as S

            cam_t = [t for t, m in reader.messages(S.TF.topic) if m.get("child_frame_id") == S.CAMERA_FRAME]
            step_t = [S.from_foxglove_time(s["timestamp"]) for s in steps.values()]
            cutoff = min(max(cam_t, default=-1), max(step_t, default=-1))
        frames = _Frames(reader.observations(decode_rgb=False), omap, meter, cutoff)
        from evaltool.logs.schemas import from_foxglove_time

        frame_steps = {from_foxglove_time(s["timestamp"]): k for k, s in steps.items()}  # a sidecar may give t_ns
        truth = _truth(reader, src, frame_steps)
        row["truth"] = None if truth is None else truth.source
        if truth is None:
            row["notes"].append("no truth: the log has no /truth/visibility and no <log>.truth.json sidecar; "
                                "trigger P/R needs annotated truth (docs/replay.md)")
        maker = None
        if strategy.config.decisions:
            maker = DECISION_MAKERS.get(cfg.decision_maker)(strategy.policy.maker_config)
            maker.reset(episode)
        goal_distance = None
        if maker is not None and maker.privileged:
            root = options.scenes_root or src.scenes_root
            if not root:
                raise ConfigError(f"decision maker {cfg.decision_maker} is privileged and needs the scene for its goal "
                                  "distance: replay a run folder whose manifest names dataset.scenes_root, or give --scenes-root")
            goal_distance = _GoalDistance(episode, preset, root, cache)
            row["privileged_goal_distance"] = f"geodesic on the navigable map of scene {episode.scene_id} under {root}"
        ids = CandidateIds(cfg.candidates.id_match_radius)
        logged_cands = _logged_candidates(reader)
        cand_stats = {"compared": 0, "same": 0}
        points = [(i, int(d["step_index"]), d) for i, d in enumerate(logged)]
        if not points:
            row["notes"].append("the log has no decisions: every frame is a decision point, no agreement")
        last_step = max(steps) if steps else -1
        evaluated = decided = agree_c = agree_t = 0
        first_div: dict[str, Any] | None = None
        early_stop: int | None = None
        prev_step: int | None = None
        triggers = {"evaluated": 0, "fired": 0, "correct": 0, "possible": 0}

        def context(index: int, step: int, cands: list) -> DecisionContext:
            s = steps[step]
            return DecisionContext(episode=episode, index=index, step=step, agent_plane=_plane(s["position"]),
                                   heading=float(s.get("heading") or 0.0), candidates=cands, omap=omap,
                                   goal_distance=goal_distance)

        def score_truth(step: int, fired: bool, query: tuple[str, ...]) -> None:
            f = truth.at(step) if truth is not None else None
            if f is None:
                return
            visible = f.visible(options.min_pixels)
            relevant = {k for k in f.relevant if k in visible} or {k for k in visible if visible[k] in f.relevant}
            triggers["evaluated"] += 1
            triggers["possible"] += bool(relevant)
            triggers["fired"] += fired
            triggers["correct"] += fired and any(visible[k] in query for k in relevant)

        def run_point(index: int, step: int, logged_d: dict | None) -> None:
            nonlocal evaluated, decided, agree_c, agree_t, first_div, early_stop
            frames.upto(step)
            if step not in steps:
                return
            evaluated += 1
            score_truth(step, False, ())  # semantics: scope none evaluates no trigger (perception lands in issue 8)
            if maker is None:
                return
            stop_here = None
            if logged_d is not None and prev_step is not None:
                for s in range(prev_step + 1, step + 1):
                    if s not in steps:
                        continue
                    frames.upto(s)
                    with meter.measure("decision_maker.check_stop"):
                        reason = maker.check_stop(context(index, s, []))
                    if reason:
                        stop_here = s
                        break
                frames.upto(step)
            cands = []
            chosen, stop = None, False
            if stop_here is not None and stop_here < step:
                early_stop = stop_here if early_stop is None else early_stop
                stop = True
            elif stop_here == step:
                stop = True
            else:
                s = steps[step]
                try:
                    with meter.measure("geometry.candidates"):
                        cands = generate_candidates(omap, _plane(s["position"]), float(s.get("heading") or 0.0),
                                                    cfg.candidates, cfg.candidate_set, ids)
                except GeometryError:
                    cands = []
                if logged_d is not None and logged_cands.get(step):
                    cand_stats["compared"] += 1
                    cand_stats["same"] += _same_set(cands, logged_cands[step].pop(0))
                with meter.measure("decision_maker.decide"):
                    d = maker.decide(context(index, step, cands))
                stop = bool(d.stop)
                chosen = next((c for c in cands if c.id == d.candidate_id), None)
            decided += 1
            if logged_d is None:
                return
            by_c, by_t = _agrees(logged_d, chosen, stop, options.agreement_radius)
            agree_c += by_c
            agree_t += by_t
            if not by_t and first_div is None:
                first_div = {"index": index, "step": step,
                             "logged": "stop" if logged_d.get("stop") else logged_d.get("candidate_id"),
                             "replayed": "stop" if stop else (None if chosen is None else chosen.id),
                             **({"early_stop_step": stop_here} if stop_here is not None and stop_here < step else {})}
            if logged_d.get("target") is not None:
                omap.mark_visited(_plane(logged_d["target"]))  # the logged run went there

        if points:
            for index, step, d in points:
                if step > last_step:
                    row["notes"].append(f"decision {index} at step {step} is past the last logged step {last_step}: not replayed")
                    break
                run_point(index, step, d)
                prev_step = step
        else:
            for step in sorted(steps):
                run_point(step, step, None)
        frames.rest()
        row.update({
            "frames": frames.count, "steps": len(steps), "decisions_logged": len(logged), "decisions_replayed": evaluated,
            "agreement": None if maker is None or not points else {
                "by_candidate": agree_c, "by_target": agree_t, "decisions": decided,
                "share_by_candidate": agree_c / decided if decided else None,
                "share_by_target": agree_t / decided if decided else None,
                "first_divergence": first_div, "early_stop_step": early_stop,
                "candidate_sets_compared": cand_stats["compared"], "candidate_sets_same": cand_stats["same"]},
            "triggers": {**triggers, **_pr(triggers)} if truth is not None else {**triggers, "precision": None, "recall": None},
            "segmentation": {"calls": 0, "pixels": 0, "seconds": 0.0},
            "cost": meter.summary(),
        })
        if reader.damage:
            last = max(steps) if steps else None
            row["truncated"] = {"damage": reader.damage, "last_step": last, "frames": frames.count,
                                "frames_without_pose": frames.dropped, "decisions": len(logged)}
            row["notes"].append(f"truncated log: replayed up to step {last} ({frames.count} frames, {len(logged)} decisions; "
                                f"{frames.dropped} frames past the last pose unused); {reader.damage}")
    row["seconds"] = time.perf_counter() - t0
    row["frames_per_s"] = row["frames"] / row["seconds"] if row["seconds"] > 0 else None
    return row


def _pr(t: dict[str, int]) -> dict[str, float | None]:
    """Trigger precision = correct / fired, recall = correct / possible (``None`` when the denominator is 0)."""
    return {"precision": t["correct"] / t["fired"] if t["fired"] else None,
            "recall": t["correct"] / t["possible"] if t["possible"] else None}
