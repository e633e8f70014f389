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

from evaltool.agent.truth import LoggedFrames
from evaltool.errors import ConfigError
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
            from evaltool.sim.presets import get_preset

            get_preset(self.preset)


def scene_truth(episode, preset, scenes_root: str, cache: dict | None = None):
    """Privileged: the :class:`~evaltool.agent.truth.GroundTruth` handle of a logged episode, from its
    scene (objects, categories, centres) and the geodesic distance to its goal on the scene's navigable
    map; what a privileged component (the oracle) needs. The replay itself never steps a simulator."""
    from evaltool.agent.truth import GroundTruth
    from evaltool.scenes.resolve import open_scene
    from evaltool.sim.geodesic import distances_to_goal
    from evaltool.sim.navigable import compute_navigable_map

    start = np.asarray(episode.start_position, dtype=float)
    key = (episode.scene_id, str(scenes_root), preset.name)
    cache = {} if cache is None else cache
    item = cache.get(key)
    if item is None or not bool(item[1].is_navigable(start)):
        scene = item[0] if item is not None else open_scene(episode.scene_id, scenes_root)
        item = (scene, compute_navigable_map(scene, preset.agent_radius, preset.agent_height, start=start))
        cache[key] = item
    scene, navmap = item
    goals = episode.goal_positions if episode.goals else None

    def goal_distance(points) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.min(np.stack([distances_to_goal(navmap, pts, g) for g in goals]), axis=0)

    return GroundTruth(scene.objects, tuple(episode.sub_instructions), goal_distance if goals is not None else None,
                       str(episode.episode_id))


class LoggedAgent:
    """The env-like view of the logged agent that SparseNav's episode state reads (pose, step count,
    preset, episode): open loop, it only moves to the logged pose of the step it is set to."""

    done = False

    def __init__(self, episode, preset, steps: dict[int, dict]):
        self.episode, self.preset, self._steps = episode, preset, steps
        self.num_actions = min(steps) if steps else 0

    def at(self, step: int) -> LoggedAgent:
        self.num_actions = int(step)
        return self

    @property
    def plane_position(self) -> np.ndarray:
        return _plane(self._steps[self.num_actions]["position"])

    @property
    def heading(self) -> float:
        h = self._steps[self.num_actions].get("heading")
        return 0.0 if h is None else float(h)

    def step(self, action):  # pragma: no cover - the loop's execution is never run in a replay
        raise ConfigError("open-loop replay: the logged agent does not act")


class _Records:
    """Hooks that keep what the loop's perception step reports at each decision."""

    def __init__(self):
        self.records: dict[int, dict] = {}

    def on_perception(self, index, record, *, trigger, segmenter, landmarks=None) -> None:
        self.records[index] = record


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

    def __init__(self, it, observe, meter: CostMeter, cutoff_ns: int | None = None):
        self._it, self._observe, self._meter = it, observe, meter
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
                self._observe(obs)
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
    target, cid = logged.get("target"), logged.get("candidate_id")
    if cid is None:
        return chosen is None, chosen is None
    if chosen is None:
        return False, False
    if target is None:  # a log without targets: only the id can be compared
        return chosen.id == cid, chosen.id == cid
    d = float(np.linalg.norm(_plane(chosen.position) - _plane(target)))
    by_target = d <= radius
    return by_target and chosen.id == logged["candidate_id"], by_target


def _logged_candidates(reader) -> dict[int, list[list[dict]]]:
    from evaltool.logs import schemas as S

    out: dict[int, list[list[dict]]] = {}
    for _, m in reader.messages(S.CANDIDATES.topic):
        out.setdefault(int(m["step_index"]), []).append(m["candidates"])
    return out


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


def replay_episode(src: ReplaySource, strategy: Strategy, options: ReplayOptions, cache: dict | None = None) -> dict[str, Any]:
    """One (log, strategy) replay as a JSON-ready row (see docs/replay.md for the fields); ``cache`` keeps
    scenes and navigable maps across episodes of one scene (privileged components only)."""
    from evaltool.logs import schemas as S
    from evaltool.logs.reader import EpisodeLogReader

    t0 = time.perf_counter()
    policy, cfg = strategy.policy, strategy.sparsenav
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
        truth = _truth(reader, src, frame_steps)
        row["truth"] = None if truth is None else truth.source
        if truth is None:
            row["notes"].append("no truth: the log has no /truth/visibility and no <log>.truth.json sidecar; "
                                "trigger P/R needs annotated truth (docs/replay.md)")

        # the strategy's components, built as the closed loop builds them (SparseNavPolicy.start_episode)
        from evaltool.agent.decision import DECISION_MAKERS
        from evaltool.logs.truth import log_ground_truth
        from evaltool.perception.instructions import INSTRUCTION_MANAGERS
        from evaltool.perception.segmenters import SEGMENTERS

        maker_cls = DECISION_MAKERS.get(cfg.decision_maker) if strategy.config.decisions else None
        grounding_on = cfg.semantic_scope != "none"
        has_instances = S.TRUTH_INSTANCES.topic in reader.topics()
        scene_needs = [n for n, c in ((cfg.decision_maker, maker_cls),) if c is not None and c.privileged]
        log_needs = [n for n, need in ((cfg.instruction_manager, INSTRUCTION_MANAGERS.get(cfg.instruction_manager).privileged),
                                       (cfg.segmenter, grounding_on and SEGMENTERS.get(cfg.segmenter).privileged),
                                       ("visibility stand-in", grounding_on and policy.make_trigger().needs_visibility
                                        and cfg.visibility_judge == "stand-in")) if need]
        handle = None
        if scene_needs:
            root = options.scenes_root or src.scenes_root
            if not root:
                raise ConfigError(f"privileged component(s) {', '.join(scene_needs)} need the episode's ground truth (the scene): "
                                  "replay a run folder whose manifest names dataset.scenes_root, or give --scenes-root")
            handle = scene_truth(episode, preset, root, cache)
            row["privileged_truth"] = f"scene {episode.scene_id} under {root} (objects, geodesic goal distance)"
        elif truth is not None and truth.source == "log":
            handle = log_ground_truth(truth, episode)  # the objects the log saw, the gold sub-instructions
        needs_instances = [n for n in log_needs if n != cfg.instruction_manager]
        if log_needs and handle is None or needs_instances and not has_instances:
            raise ConfigError(f"privileged component(s) {', '.join(log_needs)} need the log's ground truth (a --record log "
                              "with /truth/objects and /truth/instances); this log has none")
        agent = LoggedAgent(episode, preset, steps)
        ep = policy.start_episode(agent, handle, decisions=strategy.config.decisions)  # as the closed loop builds it
        maker = ep.maker if strategy.config.decisions else None
        cutoff = None
        if reader.damage:  # frames past the last surviving pose would get a stale one
            cam_t = [t for t, m in reader.messages(S.TF.topic) if m.get("child_frame_id") == S.CAMERA_FRAME]
            cutoff = min(max(cam_t, default=-1), max(frame_steps, default=-1))
        decode_rgb = bool(policy.needs_rgb)
        logged_frames = LoggedFrames()  # the instance images reach the loop only through the handle
        if handle is not None:
            handle.set_frames(logged_frames)
        frames = _Frames(reader.observations(decode_rgb=decode_rgb, instances=grounding_on and has_instances),
                         lambda f: ep.observe(logged_frames.feed(f)), meter, cutoff)
        hooks = _Records()
        logged_trig = {int(m["decision"]): m for _, m in reader.messages(S.TRIGGER.topic) if m.get("decision") is not None}
        logged_seg = len(reader.messages(S.SEGMENTATION.topic))
        trig_cmp = {"compared": 0, "same": 0}
        logged_cands = _logged_candidates(reader)
        cand_stats = {"compared": 0, "same": 0, "close": 0}
        points = [(i, int(d["step_index"]), d) for i, d in enumerate(logged)]
        if not points:
            row["notes"].append("the log has no decisions: every frame is a decision point, no agreement")
        last_step = max(steps) if steps else -1
        evaluated = decided = agree_c = agree_t = 0
        first_div: dict[str, Any] | None = None
        early_stop: int | None = None
        prev_step: int | None = None
        # per evaluated decision: (fired, relevant keys, relevant keys the query asks for), scored by
        # evaltool.metrics.perception (the paper's per-appearance-event definition)
        scored: list[tuple[bool, frozenset, frozenset]] = []

        def score_truth(step: int, fired: bool, query: tuple[str, ...]) -> None:
            f = truth.at(step) if truth is not None else None
            if f is None:
                return
            visible = f.visible(options.min_pixels)
            relevant = {k for k in f.relevant if k in visible} or {k for k in visible if visible[k] in f.relevant}
            scored.append((bool(fired), frozenset(relevant), frozenset(k for k in relevant if visible[k] in query)))

        def perceive(index: int, step: int) -> None:
            """Steps 2-4 as the loop runs them; P/R from the loop's own record where it has truth."""
            ep.state.query = ep.query()
            if ep.grounding is None:
                score_truth(step, False, ep.state.query)
                return
            with meter.measure("perception.step"):
                ep.perceive(index, ep.state.query, hooks)
            rec = hooks.records[index]
            if rec["relevant"] is None:
                score_truth(step, rec["fired"], tuple(rec["query"]))
            else:
                keys = frozenset(str(k) for k in rec["relevant"])
                scored.append((bool(rec["fired"]), keys, frozenset(str(k) for k in rec["prompted"])))
            lt = logged_trig.get(index)
            if lt is not None:
                trig_cmp["compared"] += 1
                trig_cmp["same"] += (bool(lt["fired"]) == rec["fired"] and list(lt["query"]) == list(rec["query"])
                                     and lt.get("relevant") == rec["relevant"])

        def run_point(index: int, step: int, logged_d: dict | None) -> None:
            nonlocal evaluated, decided, agree_c, agree_t, first_div, early_stop
            stop_here = None
            if maker is not None and logged_d is not None and prev_step is not None:
                for s in range(prev_step + 1, step + 1):  # the execution feedback after each logged action
                    if s not in steps:
                        continue
                    frames.upto(s)
                    agent.at(s)
                    with meter.measure("decision_maker.check_stop"):
                        reason = maker.check_stop(ep.context(index, []))
                    if reason:
                        stop_here = s
                        break
            frames.upto(step)
            if step not in steps:
                return
            evaluated += 1
            agent.at(step)
            chosen, stop = None, False
            if stop_here is not None:  # the strategy stops here (or earlier): no perception, no decision
                stop = True
                if stop_here < step:
                    early_stop = stop_here if early_stop is None else early_stop
            else:
                perceive(index, step)
                with meter.measure("geometry.candidates"):
                    cands = ep.candidates()
                if logged_d is not None and logged_cands.get(step):
                    same, close = _same_set(cands, logged_cands[step].pop(0))
                    cand_stats["compared"] += 1
                    cand_stats["same"] += same
                    cand_stats["close"] += close
                if maker is not None:
                    with meter.measure("decision_maker.decide"):
                        d = maker.decide(ep.context(index, cands))
                    ep.apply(d)
                    stop = bool(d.stop)
                    chosen = next((c for c in cands if c.id == d.candidate_id), None)
            if maker is None or logged_d is None:
                if logged_d is not None and logged_d.get("target") is not None:
                    ep.omap.mark_visited(_plane(logged_d["target"]))
                return
            decided += 1
            by_c, by_t = _agrees(logged_d, chosen, stop, options.agreement_radius)
            agree_c += by_c
            agree_t += by_t
            if not by_t and first_div is None:
                first_div = {"index": index, "step": step,
                             "logged": "stop" if logged_d.get("stop") else logged_d.get("candidate_id"),
                             "replayed": "stop" if stop else (None if chosen is None else chosen.id),
                             **({"early_stop_step": stop_here} if stop_here is not None and stop_here < step else {})}
            if logged_d.get("target") is not None:
                ep.omap.mark_visited(_plane(logged_d["target"]))  # the logged run went there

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
            "candidate_sets": dict(cand_stats),
            "agreement": None if maker is None or not points else {
                "by_candidate": agree_c, "by_target": agree_t, "decisions": decided,
                "share_by_candidate": agree_c / decided if decided else None,
                "share_by_target": agree_t / decided if decided else None,
                "first_divergence": first_div, "early_stop_step": early_stop},
            "triggers": {**_trigger_row(scored, truth is not None),
                         "definition": None if truth is None else (
                             "loop record (instance images)" if any(r["relevant"] is not None for r in hooks.records.values())
                             else f"truth track ({truth.source}), >= {options.min_pixels} px")},
            "segmentation": ({"calls": 0, "pixels": 0, "seconds": 0.0} if ep.grounding is None else
                             {"calls": ep.grounding.calls, "pixels": ep.grounding.pixels, "seconds": ep.grounding.seconds}),
            "logged": {"triggers_compared": trig_cmp["compared"], "triggers_same": trig_cmp["same"],
                       "triggers_fired": sum(bool(m.get("fired")) for m in logged_trig.values()),
                       "segmentation_calls": logged_seg},
            "perception": [{k: r[k] for k in ("decision", "step", "fired", "reason", "query", "active", "visible", "relevant",
                                              "segments", "updated", "pixels")} for r in hooks.records.values()],
            "perception_block": None if ep.grounding is None else ep.grounding.summary(),
            "progress": {"active": ep.state.progress.active, "sub_goals": len(ep.task.sub_goals)},
            "loop_stats": dict(ep.stats),
            "cost": meter.summary(),
        })
        if reader.damage:
            last = max(steps) if steps else None
            row["truncated"] = {"damage": reader.damage, "last_step": last, "frames": frames.count,
                                "frames_without_pose": frames.dropped, "decisions": len(logged)}
            row["notes"].append(f"truncated log: replayed up to step {last} ({frames.count} frames, {len(logged)} decisions; "
                                f"{frames.dropped} frames past the last pose unused); {reader.damage}")
        block = row["perception_block"]
        if block is not None:  # the closed loop's perception metrics, from the loop's own records
            from evaltool.metrics.perception import episode_metrics, from_block

            pe = from_block(episode.episode_id, block)
            m = episode_metrics(pe)
            row["memory"] = {k: m[k] for k in ("localization_error_mean", "localization_error_median", "matched_entries",
                                               "unmatched_entries", "queried_landmarks", "never_localized_share")}
            row["memory"].update(entries=len(block["landmarks"]), skips=block["skips"])
            if pe.relevant is not None:
                row["triggers"] = {**_trigger_row(m, True), "definition": "loop record (instance images)"}
    row["seconds"] = time.perf_counter() - t0
    row["frames_per_s"] = row["frames"] / row["seconds"] if row["seconds"] > 0 else None
    return row


def _trigger_row(scored, with_truth: bool) -> dict[str, Any]:
    """A row's ``triggers``: the counts of :func:`evaltool.metrics.perception.trigger_counts` (from the
    scored decisions, or already counted) with ``precision`` / ``recall`` (the paper's) and the
    per-decision variant's (``None`` without truth or for a 0 denominator)."""
    from evaltool.metrics.perception import pr, trigger_counts

    if isinstance(scored, dict):
        counts = {k: scored[k] for k in ("decisions", "triggers", "correct_triggers", "appearance_events", "triggered_events",
                                         "correct_triggers_per_decision", "possible_triggers_per_decision")}
    else:
        fired = [f for f, _, _ in scored]
        counts = trigger_counts(fired, [r for _, r, _ in scored] if with_truth else None,
                                [q for _, _, q in scored] if with_truth else None)
    p = pr(counts)
    return {**counts, "precision": p["trigger_precision"], "recall": p["trigger_recall"],
            "precision_per_decision": p["trigger_precision_per_decision"],
            "recall_per_decision": p["trigger_recall_per_decision"]}
