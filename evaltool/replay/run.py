"""``replay_logs(paths, strategies, options) -> ReplayResult``: every log with every strategy, open loop.

One (log, strategy) that fails with an :class:`~evaltool.errors.EvaltoolError` is kept as a failed row
with its reason (never dropped); the others still run. With ``out`` the result is written as a replay
folder: ``replay.json`` (strategies, options, aggregates, notes, every row) and ``per_episode.jsonl``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from evaltool.errors import ConfigError, EvaltoolError
from evaltool.io.outputs import check_folder_outputs, check_output_dir
from evaltool.io.run_files import MANIFEST
from evaltool.metrics.perception import TRIGGER_COUNTS, from_block, pr, summarize
from evaltool.replay.folder import ReplayFolder, read_state, replay_hash
from evaltool.replay.open_loop import OPEN_LOOP_NOTE, ReplayOptions, replay_episode
from evaltool.replay.sources import find_sources
from evaltool.replay.strategy import Strategy, check_labels
from evaltool.runs.interrupts import checkpoint, critical, interruptible

REPLAY_SCHEMA_VERSION = 1
RESULT_FILE = "replay.json"
ROWS_FILE = "per_episode.jsonl"


@dataclass
class ReplayResult:
    """Rows per (episode log, strategy), aggregates per strategy label, notes for the table."""

    rows: list[dict[str, Any]]
    strategies: list[dict[str, Any]]
    options: ReplayOptions
    aggregates: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    out_dir: Path | None = None

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "ok"]

    def to_json(self) -> dict[str, Any]:
        return {"schema_version": REPLAY_SCHEMA_VERSION, "kind": "evaltool.replay", "open_loop": True,
                "note": OPEN_LOOP_NOTE, "options": asdict(self.options), "strategies": self.strategies,
                "aggregates": self.aggregates, "notes": self.notes, "seconds": round(self.seconds, 3), "rows": self.rows}


def _ratio(a: float, b: float) -> float | None:
    return a / b if b else None


def aggregate(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Pooled numbers of one strategy's ok rows (ratios of sums over decisions, as closed-loop P/R)."""
    ok = [r for r in rows if r["status"] == "ok"]
    agr = [r["agreement"] for r in ok if r.get("agreement")]
    with_truth = [r for r in ok if r.get("truth")]
    trig = _trigger_sums([r["triggers"] for r in with_truth])
    seg = {k: sum(r["segmentation"][k] for r in ok) for k in ("calls", "pixels", "seconds")}
    divs = [a["first_divergence"]["index"] for a in agr if a.get("first_divergence")]
    frames = sum(r["frames"] for r in ok)
    secs = sum(r["seconds"] for r in ok)
    return {
        "episodes": len(ok), "failed": len(rows) - len(ok), "frames": frames,
        "decisions": sum(r["decisions_replayed"] for r in ok),
        "agree_by_candidate": _ratio(sum(a["by_candidate"] for a in agr), sum(a["decisions"] for a in agr)),
        "agree_by_target": _ratio(sum(a["by_target"] for a in agr), sum(a["decisions"] for a in agr)),
        "diverged_episodes": len(divs), "first_divergence_median": sorted(divs)[len(divs) // 2] if divs else None,
        "episodes_with_truth": len(with_truth), "triggers": trig,
        **{k: v if with_truth else None for k, v in pr(trig).items()},
        **_perception(ok),
        "segmentation_calls": seg["calls"], "segmentation_pixels": seg["pixels"], "segmentation_seconds": seg["seconds"],
        "seconds": secs, "frames_per_s": _ratio(frames, secs),
    }


def _trigger_sums(rows: list[dict[str, Any]]) -> dict[str, int | None]:
    """The rows' trigger counts summed (a count no row has stays ``None``)."""
    out: dict[str, int | None] = {}
    for k in TRIGGER_COUNTS:
        vals = [r[k] for r in rows if r.get(k) is not None]
        out[k] = sum(vals) if vals else None
    return out


def _perception(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Localization error, never-localized share and, where every row has the loop's truth records, pooled
    trigger P/R with an episode-bootstrap 95 % interval (:func:`evaltool.metrics.perception.summarize`)."""
    blocks = [from_block(r["episode_id"], r["perception_block"]) for r in rows if r.get("perception_block")]
    if not blocks:
        return {"localization_error_median": None, "never_localized_share": None}
    s = summarize(blocks, n_boot=1000, seed=0)
    out = {"localization_error_mean": s["localization_error_mean"], "localization_error_median": s["localization_error_median"],
           "never_localized_share": s["never_localized_share"], "perception": s}
    if s["episodes_with_truth"] == len(rows):
        out.update({k: s[k] for k in ("trigger_precision", "trigger_recall", "trigger_precision_per_decision",
                                      "trigger_recall_per_decision")}, trigger_ci95=s["ci95"])
    return out


def replay_logs(paths: list[str | Path], strategies: list[Strategy], options: ReplayOptions | None = None, *,
                out: str | Path | None = None, overwrite: bool = False, resume: bool = False) -> ReplayResult:
    """Replay every log under ``paths`` with every strategy; write a replay folder when ``out`` is given
    (row by row; ``resume``: continue an interrupted replay there). SIGINT / SIGTERM: the folder's
    ``replay.json`` says ``interrupted`` and its finished rows are kept."""
    with interruptible():
        return _replay_logs(paths, strategies, options, out, overwrite, resume)


def _replay_logs(paths, strategies: list[Strategy], options: ReplayOptions | None, out, overwrite: bool,
                 resume: bool) -> ReplayResult:
    options = options or ReplayOptions()
    if not strategies:
        raise ConfigError("no strategy given (--strategy FILE.yaml)")
    check_labels(strategies)
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        check_out(out_dir, paths, strategies, options, overwrite=overwrite)
    sources = find_sources(list(paths))
    described = [s.describe() for s in strategies]
    folder = None
    if out_dir is not None:
        with critical(hold=True):
            folder = ReplayFolder(out_dir, replay_hash(described, options, sources), result_file=RESULT_FILE,
                                  rows_file=ROWS_FILE, overwrite=overwrite, resume=resume)
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    cache: dict = {}
    try:
        checkpoint()
        for strategy in strategies:
            for src in sources:
                kept = folder.rows.get((strategy.label, str(src.log))) if folder is not None else None
                if kept is not None:
                    rows.append(kept)
                    continue
                try:
                    row = replay_episode(src, strategy, options, cache)
                except EvaltoolError as exc:
                    row = {"log": str(src.log), "strategy": strategy.label, "status": "failed", "error": exc.format(),
                           "notes": []}
                with critical():
                    rows.append(row)
                    if folder is not None:
                        folder.add_row(row, _line(row))
        result = ReplayResult(rows=rows, strategies=described, options=options, seconds=time.perf_counter() - t0)
        result.aggregates = {s.label: aggregate([r for r in rows if r["strategy"] == s.label]) for s in strategies}
        result.notes = _notes(result, strategies)
        if folder is not None:
            with critical():
                folder.complete("".join(_line(r) + "\n" for r in rows), result.to_json(),
                                lambda doc: json.dumps(doc, indent=1, allow_nan=False, default=_plain))
                result.out_dir = out_dir
    except BaseException as exc:
        if folder is not None:
            with critical(hold=True):
                stop = folder.close(exc)
            if stop is not None:
                raise stop from None
        raise
    if folder is not None:
        folder.close(None)
    return result


def _inputs(paths: list[str | Path], strategies: list[Strategy], options: ReplayOptions) -> list[Path]:
    """What a replay reads: the logs and folders given, the run folder of a log given inside one
    (``RUN/episodes/<id>.mcap``), the strategy files and the scenes root."""
    out = [Path(p) for p in paths]
    out += [p.parent.parent for p in out if p.parent.name == "episodes" and (p.parent.parent / MANIFEST).is_file()]
    out += [Path(s.path) for s in strategies if s.path]
    return out + ([Path(options.scenes_root)] if options.scenes_root else [])


def check_out(out_dir: Path, paths: list[str | Path], strategies: list[Strategy], options: ReplayOptions, *,
              overwrite: bool = False) -> None:
    """Before any work: ``--out`` is no input, holds no run, and its files are replaced only with
    ``overwrite`` (a user's ``per_episode.jsonl``, an earlier replay)."""
    check_output_dir(out_dir, inputs=_inputs(paths, strategies, options), what="--out")
    if (out_dir / MANIFEST).is_file():
        raise ConfigError(f"holds a run ({MANIFEST}): a replay never replaces a run's files; choose another --out",
                          path=out_dir)
    ours = read_state(out_dir / RESULT_FILE) is not None
    # an earlier replay of ours is ReplayFolder's to refuse (without --overwrite) or resume (--resume)
    check_folder_outputs(out_dir, (RESULT_FILE, ROWS_FILE), ours=lambda _: ours, overwrite=overwrite, what="--out")


def _line(row: dict[str, Any]) -> str:
    return json.dumps(row, allow_nan=False, default=_plain)


def _notes(result: ReplayResult, strategies: list[Strategy]) -> list[str]:
    notes = [OPEN_LOOP_NOTE]
    o = result.options
    notes.append(f"agreement: the replayed target within {o.agreement_radius:g} m of the logged one (by candidate: and "
                 "the same id); trigger P/R as the paper defines them: precision = fired while an object relevant to "
                 "the active sub-instruction is visible / fired, recall = appearance events (such an object entering "
                 "view) followed by a call while it stays in view / appearance events (the loop's record, from the "
                 f"log's instance images; logs with only /truth/visibility or a sidecar: the visible (>= {o.min_pixels} "
                 "px) objects of the benchmark's active sub-instruction, a call counting for those its query names); "
                 "localization error: memory entry to the nearest true object of its label")
    stand = sorted({x for s in strategies for x in s.stand_ins})
    if stand:
        notes.append("stand-ins: " + "; ".join(stand))
    ok = [r for r in result.rows if r["status"] == "ok"]
    if any(r.get("privileged_truth") for r in ok):
        notes.append("privileged ground truth (replay, for privileged components such as the oracle): the scene's "
                     "objects and the geodesic goal distance on its navigable map, computed without stepping a simulator")
    no_truth = sorted({r["episode_id"] for r in ok if not r.get("truth")})
    if no_truth:
        notes.append(f"no truth for {len(no_truth)} episode(s) ({', '.join(no_truth[:8])}): trigger P/R needs annotated "
                     "truth (a --record log's /truth/visibility or a <log>.truth.json sidecar, docs/replay.md); counts "
                     "and cost are shown")
    for r in ok:
        if r.get("truncated"):
            t = r["truncated"]
            notes.append(f"truncated log {Path(r['log']).name} ({r['strategy']}): replayed to step {t['last_step']}, "
                         f"{t['frames']} frames, {t['decisions']} decisions; {t['damage']}")
    for r in result.failed:
        notes.append(f"failed: {Path(r['log']).name} with {r['strategy']}: {r['error']}")
    return notes


def _plain(v: Any) -> Any:
    import numpy as np

    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON-ready: {type(v).__name__}")
