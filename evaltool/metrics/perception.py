"""Perception metrics: trigger precision / recall, landmark localization error, perception cost.

Computed from per-decision records alone, so the same functions score a run's per-episode rows, its
episode logs (:func:`evaltool.logs.scoring.load_perception`) and an open-loop replay; they never touch
the simulator. docs/perception.md ("Metrics") states the definitions; in short:

- **Trigger precision / recall (the paper's, the default).** At each decision the record holds the
  *relevant* objects: those visible (>= ``min_pixels``) and relevant to the **active** sub-instruction
  (its landmark labels, never the look-ahead ones). A trigger (a decision where it fired) is correct
  when some relevant object was visible then. An *appearance event* is an object entering the relevant
  set: relevant at decision t and not at t - 1 (or t = 0); it lasts while the object stays relevant.
  The event is triggered when the trigger fires at one of the decisions it lasts (the appearance
  decision included) with the object among those the call prompts for. Precision = correct triggers /
  triggers; recall = triggered events / appearance events. No "not yet localized" clause.
- **Per-decision variant** (its own names, ``*_per_decision``): correct when it fired while a visible
  gold landmark of a queried label (look-ahead included) was not yet reliably localized; recall =
  those / decisions where such an object was visible. Kept for comparison with earlier numbers.
- Both pooled as ratios of sums over episodes; the 95 % interval resamples episodes (seeded).
- Localization: each memory entry is matched to the nearest gold landmark of its label within
  ``match_radius`` (m; default :data:`MATCH_RADIUS`); its error is that distance (mean and median over
  matched entries). A queried gold landmark (its category was an active label) that no entry matched
  was never localized; the share of those is reported. Entries with no such match are counted.
- Cost (:data:`COST_MODEL`): per segmentation call the labels prompted, one image-encoder pass and one
  prompt-decoder pass per label (how a promptable open-vocabulary segmenter such as SAM 3 spends it),
  plus calls, input pixels and wall seconds (the stand-ins' seconds are not a segmenter's cost).

Numpy and stdlib only (and the category names of :mod:`evaltool.scenes.categories`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evaltool.scenes.categories import canonical_category as canon  # "sofa" names a couch on real scans
from evaltool.scenes.lookup import RELEVANCE_CAVEAT

#: an entry farther than this from every gold landmark of its label matches none (m)
MATCH_RADIUS = 3.0
#: the cost model's name and units, repeated wherever its numbers are printed
COST_MODEL = ("promptable segmenter (SAM 3 style): 1 image-encoder pass per call + 1 prompt-decoder pass "
              "per label prompted")


def call_passes(labels: int) -> tuple[int, int]:
    """(image-encoder passes, prompt-decoder passes) of one call prompting ``labels`` labels."""
    return (1, int(labels)) if labels > 0 else (0, 0)


@dataclass(frozen=True)
class GoldLandmark:
    """A landmark the benchmark annotates: object id, category, centre (3,) m."""

    object_id: str
    category: str
    centre: np.ndarray


Keys = frozenset  # object keys of one decision (ids as str)


@dataclass(frozen=True)
class PerceptionEpisode:
    """One episode's perception records.

    Attributes:
        fired: (D,) bool, the trigger fired at each decision.
        relevant: per decision, the keys of the visible objects relevant to the active sub-instruction
            (``None``: no ground truth was recorded).
        prompted: per decision, the relevant keys the decision's query asks for (``None``: all of them).
        unlocalized: per decision, the per-decision variant's set (visible gold landmarks of a queried
            label not yet reliably localized; ``None``: not recorded).
        calls, pixels, seconds: segmentation cost (count, pixels, s).
        labels, encoder_passes, decoder_passes: labels prompted over all calls and the cost model's passes.
        entries: (label, centre (3,)) of every memory entry's last state.
        gold: the episode's gold landmarks.
        queried: labels that were active at some decision.
        relevance: how relevance was decided (``landmark ids`` or ``category``, on real scans).
    """

    episode_id: str
    fired: np.ndarray
    relevant: tuple[Keys, ...] | None
    prompted: tuple[Keys, ...] | None = None
    unlocalized: tuple[Keys, ...] | None = None
    calls: int = 0
    pixels: int = 0
    seconds: float = 0.0
    labels: int = 0
    encoder_passes: int = 0
    decoder_passes: int = 0
    entries: tuple[tuple[str, np.ndarray], ...] = ()
    gold: tuple[GoldLandmark, ...] = ()
    queried: frozenset[str] = field(default_factory=frozenset)
    relevance: str = "landmark ids"


def key_sets(values: Sequence[Iterable | None]) -> tuple[Keys, ...] | None:
    """Per-decision id lists as key sets; ``None`` when any decision has none (no truth recorded)."""
    if any(v is None for v in values):
        return None
    return tuple(frozenset(str(k) for k in v) for v in values)


def recorded(decisions: Sequence[dict], key: str) -> tuple[Keys, ...] | None:
    """A per-decision id-list field as key sets, ``None`` unless every decision has it (older records)."""
    return key_sets([d.get(key) for d in decisions]) if decisions and all(key in d for d in decisions) else None


@dataclass(frozen=True)
class AppearanceEvent:
    """One object entering the relevant set: decisions [start, end], first triggering decision or ``None``."""

    key: str
    start: int
    end: int
    triggered_at: int | None


def appearance_events(fired: Sequence[bool], relevant: Sequence[Keys],
                      prompted: Sequence[Keys] | None = None) -> list[AppearanceEvent]:
    """The appearance events of one decision sequence (module docstring), in order of start."""
    events: list[AppearanceEvent] = []
    open_: dict[str, list] = {}  # key -> [start, end, triggered_at]
    for t, rel in enumerate(relevant):
        for k in [k for k in open_ if k not in rel]:
            s, e, hit = open_.pop(k)
            events.append(AppearanceEvent(k, s, e, hit))
        for k in sorted(rel):
            if k not in open_:
                open_[k] = [t, t, None]
            open_[k][1] = t
        if fired[t]:
            for k in (rel if prompted is None else prompted[t] & rel):
                if open_[k][2] is None:
                    open_[k][2] = t
    events += [AppearanceEvent(k, s, e, hit) for k, (s, e, hit) in open_.items()]
    return sorted(events, key=lambda ev: (ev.start, ev.key))


def trigger_counts(fired: Sequence[bool], relevant: Sequence[Keys] | None, prompted: Sequence[Keys] | None = None,
                   unlocalized: Sequence[Keys] | None = None) -> dict[str, int | None]:
    """One episode's trigger counts under both definitions (``None`` where the truth is missing)."""
    f = np.asarray(fired, dtype=bool)
    out: dict[str, int | None] = {"decisions": int(len(f)), "triggers": int(f.sum()), "correct_triggers": None,
                                  "appearance_events": None, "triggered_events": None,
                                  "correct_triggers_per_decision": None, "possible_triggers_per_decision": None}
    if relevant is not None:
        served = relevant if prompted is None else [p & r for p, r in zip(prompted, relevant, strict=True)]
        ev = appearance_events(f, relevant, prompted)
        out.update(correct_triggers=int(sum(1 for x, s in zip(f, served, strict=True) if x and s)),
                   appearance_events=len(ev), triggered_events=sum(1 for e in ev if e.triggered_at is not None))
    if unlocalized is not None:
        need = np.array([bool(u) for u in unlocalized], dtype=bool)
        out.update(correct_triggers_per_decision=int((f & need).sum()), possible_triggers_per_decision=int(need.sum()))
    return out


def pr(counts: dict[str, Any]) -> dict[str, float | None]:
    """Precision and recall of (summed) counts under both definitions (``None`` for a 0 denominator)."""
    def r(a, b):
        return None if counts.get(a) is None or not counts.get(b) else counts[a] / counts[b]

    return {"trigger_precision": r("correct_triggers", "triggers"),
            "trigger_recall": r("triggered_events", "appearance_events"),
            "trigger_precision_per_decision": r("correct_triggers_per_decision", "triggers"),
            "trigger_recall_per_decision": r("correct_triggers_per_decision", "possible_triggers_per_decision")}


#: one episode's trigger counts (:func:`trigger_counts`), in its order
TRIGGER_COUNTS = ("decisions", "triggers", "correct_triggers", "appearance_events", "triggered_events",
                  "correct_triggers_per_decision", "possible_triggers_per_decision")


def record_sets(decisions: Sequence[dict]) -> tuple[np.ndarray, tuple[Keys, ...] | None, tuple[Keys, ...] | None,
                                                    tuple[Keys, ...] | None]:
    """(fired, relevant, prompted, unlocalized) of per-decision records (``DecisionRecord.as_dict`` or
    :func:`track_record`): what :func:`trigger_counts` reads."""
    return (np.array([bool(d["fired"]) for d in decisions], dtype=bool), key_sets([d.get("relevant") for d in decisions]),
            recorded(decisions, "prompted"), recorded(decisions, "relevant_unlocalized"))


def record_counts(decisions: Sequence[dict], *, with_truth: bool = True, per_decision: bool = True) -> dict[str, int | None]:
    """One episode's trigger counts from its per-decision records (``None`` where the truth is missing;
    without ``with_truth`` the records' truth is not read, without ``per_decision`` no per-decision variant)."""
    fired, relevant, prompted, unlocalized = record_sets(decisions)
    if not with_truth:
        return trigger_counts(fired, None)
    return trigger_counts(fired, relevant, prompted, unlocalized if per_decision else None)


def track_record(frame, fired: bool, query: Sequence[str], min_pixels: int) -> dict[str, Any]:
    """A decision's trigger record from an annotated truth track's frame (``FrameTruth``: a log or sidecar
    without instance images): relevant are the visible (>= ``min_pixels``) objects the active
    sub-instruction refers to (by key, else by label), prompted those of a ``query`` label."""
    visible = frame.visible(min_pixels)
    relevant = {k for k in frame.relevant if k in visible} or {k for k in visible if visible[k] in frame.relevant}
    return {"fired": bool(fired), "relevant": sorted(relevant), "prompted": sorted(k for k in relevant if visible[k] in query)}


def trigger_row(counts: dict[str, Any]) -> dict[str, Any]:
    """Trigger counts (:data:`TRIGGER_COUNTS`) with ``precision`` / ``recall`` (the paper's) and the
    per-decision variant's (``None`` without truth or for a 0 denominator): a replay row's ``triggers``."""
    c = {k: counts[k] for k in TRIGGER_COUNTS}
    p = pr(c)
    return {**c, "precision": p["trigger_precision"], "recall": p["trigger_recall"],
            "precision_per_decision": p["trigger_precision_per_decision"],
            "recall_per_decision": p["trigger_recall_per_decision"]}


def from_block(episode_id: str, block: dict[str, Any]) -> PerceptionEpisode:
    """A per-episode row's ``perception`` block (``Grounding.summary``)."""
    decisions = block.get("decisions") or []
    gold = tuple(GoldLandmark(str(g["id"]), str(g["category"]), np.asarray(g["center"], float))
                 for g in block.get("gold_landmarks") or ())
    entries = tuple((str(e["label"]), np.asarray(e["center"], float)) for e in block.get("landmarks") or ())
    queried = frozenset(lab for d in decisions for lab in d.get("active") or ())
    fired = [d for d in decisions if d.get("fired")]
    labels = sum(len(d.get("query") or ()) for d in fired)
    enc = sum(int(d.get("encoder_passes", call_passes(len(d.get("query") or ()))[0])) for d in fired)
    dec = sum(int(d.get("decoder_passes", call_passes(len(d.get("query") or ()))[1])) for d in fired)
    return PerceptionEpisode(str(episode_id), *record_sets(decisions),
                             int(block.get("segmentation_calls", 0)), int(block.get("segmentation_pixels", 0)),
                             float(block.get("segmentation_seconds", 0.0)), labels, enc, dec, entries, gold, queried,
                             str(block.get("relevance", "landmark ids")))


def match_entries(ep: PerceptionEpisode, match_radius: float = MATCH_RADIUS) -> tuple[np.ndarray, int, int, int]:
    """(errors of matched entries (m), unmatched entries, queried gold landmarks, never localized)."""
    errors, unmatched, hit = [], 0, set()
    for label, centre in ep.entries:
        c = canon(label)
        cands = [(k, float(np.linalg.norm(g.centre - centre))) for k, g in enumerate(ep.gold) if canon(g.category) == c]
        cands = [c for c in cands if c[1] <= match_radius]
        if not cands:
            unmatched += 1
            continue
        k, d = min(cands, key=lambda c: c[1])
        errors.append(d)
        hit.add(k)
    asked = {canon(q) for q in ep.queried}
    queried = [k for k, g in enumerate(ep.gold) if canon(g.category) in asked]
    never = sum(1 for k in queried if k not in hit)
    return np.asarray(errors, dtype=float), unmatched, len(queried), never


def _mean(a: np.ndarray) -> float | None:
    return float(a.mean()) if len(a) else None


def _ratio_ci(num: np.ndarray, den: np.ndarray, n_boot: int, seed: int) -> list[float | None]:
    """95 % percentile interval of sum(num) / sum(den) over episode resamples (vectorized)."""
    n = len(num)
    if n_boot <= 0 or n == 0 or den.sum() == 0:
        return [None, None]
    idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
    nb, db = num[idx].sum(axis=1), den[idx].sum(axis=1)
    ok = db > 0
    if not ok.any():
        return [None, None]
    r = nb[ok] / db[ok]
    lo, hi = np.percentile(r, [2.5, 97.5])
    return [float(lo), float(hi)]


#: (metric, numerator count, denominator count) of the pooled trigger metrics
RATIOS = (("trigger_precision", "correct_triggers", "triggers"),
          ("trigger_recall", "triggered_events", "appearance_events"),
          ("trigger_precision_per_decision", "correct_triggers_per_decision", "triggers"),
          ("trigger_recall_per_decision", "correct_triggers_per_decision", "possible_triggers_per_decision"))
_COUNTS = ("correct_triggers", "appearance_events", "triggered_events", "correct_triggers_per_decision",
           "possible_triggers_per_decision")


def summarize(episodes: list[PerceptionEpisode], *, n_boot: int = 1000, seed: int = 0,
              match_radius: float = MATCH_RADIUS) -> dict[str, Any]:
    """Pooled perception metrics of several episodes (module docstring), JSON-ready."""
    n = len(episodes)
    per = [trigger_counts(e.fired, e.relevant, e.prompted, e.unlocalized) for e in episodes]
    out: dict[str, Any] = {"episodes": n, "episodes_with_truth": sum(1 for c in per if c["correct_triggers"] is not None),
                           "decisions": int(sum(c["decisions"] for c in per)),
                           "triggers": int(sum(c["triggers"] for c in per))}
    ci: dict[str, list[float | None]] = {}
    for k, (name, num, den) in enumerate(RATIOS):
        rows = [c for c in per if c[num] is not None]
        a = np.array([c[num] for c in rows], dtype=float)
        b = np.array([c[den] for c in rows], dtype=float)
        out[name] = float(a.sum() / b.sum()) if len(rows) and b.sum() > 0 else None
        ci[name] = _ratio_ci(a, b, n_boot, seed + k)
    for key in _COUNTS:
        vals = [c[key] for c in per if c[key] is not None]
        out[key] = int(sum(vals)) if vals else None
    out["ci95"] = ci
    out["trigger_definition"] = "paper: per appearance event, relevance to the active sub-instruction only"
    out["relevance"] = sorted({e.relevance for e in episodes})
    errs, unmatched, queried, never = [], 0, 0, 0
    for e in episodes:
        er, un, q, nv = match_entries(e, match_radius)
        errs.append(er)
        unmatched, queried, never = unmatched + un, queried + q, never + nv
    err = np.concatenate(errs) if errs else np.zeros(0)
    calls = np.array([e.calls for e in episodes], float)
    out.update({
        "localization_error_mean": _mean(err),
        "localization_error_median": float(np.median(err)) if len(err) else None,
        "matched_entries": int(len(err)),
        "unmatched_entries": int(unmatched),
        "queried_landmarks": int(queried),
        "never_localized_share": never / queried if queried else None,
        "segmentation_calls_per_episode": _mean(calls),
        "segmentation_pixels_per_episode": _mean(np.array([e.pixels for e in episodes], float)),
        "segmentation_seconds_per_episode": _mean(np.array([e.seconds for e in episodes], float)),
        "labels_prompted_per_episode": _mean(np.array([e.labels for e in episodes], float)),
        "labels_per_call": float(sum(e.labels for e in episodes) / calls.sum()) if calls.sum() else None,
        "encoder_passes_per_episode": _mean(np.array([e.encoder_passes for e in episodes], float)),
        "decoder_passes_per_episode": _mean(np.array([e.decoder_passes for e in episodes], float)),
        "cost_model": COST_MODEL,
        "match_radius_m": match_radius,
    })
    return out


def episode_metrics(ep: PerceptionEpisode) -> dict[str, Any]:
    """The per-episode row's perception metrics (no interval)."""
    s = summarize([ep], n_boot=0)
    keep = ("decisions", "triggers", "correct_triggers", "appearance_events", "triggered_events", "trigger_precision",
            "trigger_recall", "correct_triggers_per_decision", "possible_triggers_per_decision",
            "trigger_precision_per_decision", "trigger_recall_per_decision",
            "localization_error_mean", "localization_error_median", "matched_entries", "unmatched_entries",
            "queried_landmarks", "never_localized_share")
    return {**{k: s[k] for k in keep}, "segmentation_calls": ep.calls, "segmentation_pixels": ep.pixels,
            "segmentation_seconds": round(ep.seconds, 6), "labels_prompted": ep.labels,
            "encoder_passes": ep.encoder_passes, "decoder_passes": ep.decoder_passes}


def format_summary(s: dict[str, Any], *, relevance_caveat: str | None = None) -> str:
    """A few text lines for ``evaltool score``'s table output: the paper's trigger P/R (the per-decision
    variant is in the JSON only, under its own names, never beside them)."""
    def f(v, fmt="{:.3f}"):
        return "n/a" if v is None else fmt.format(v)

    def ci(name):
        lo, hi = s["ci95"][name]
        return f"[{f(lo)}, {f(hi)}]"

    lines = [
        f"perception ({s['episodes']} episodes, {s['decisions']} decisions)",
        f"  trigger precision {f(s['trigger_precision'])} {ci('trigger_precision')}  "
        f"({f(s['correct_triggers'], '{}')} correct of {s['triggers']} fired)",
        f"  trigger recall    {f(s['trigger_recall'])} {ci('trigger_recall')}  "
        f"({f(s['triggered_events'], '{}')} of {f(s['appearance_events'], '{}')} appearance events triggered)",
        "    (the paper's definition: per appearance event, relevance to the active sub-instruction only)",
    ]
    if "category" in (s.get("relevance") or ()) and relevance_caveat:
        lines.append(f"  note: {relevance_caveat}")
    lines += [
        f"  localization error mean {f(s['localization_error_mean'], '{:.3f} m')}, median "
        f"{f(s['localization_error_median'], '{:.3f} m')} ({s['matched_entries']} entries matched, "
        f"{s['unmatched_entries']} unmatched); never localized {f(s['never_localized_share'])} of "
        f"{s['queried_landmarks']} queried landmarks",
        f"  segmentation per episode: {f(s['segmentation_calls_per_episode'], '{:.2f}')} calls, "
        f"{f(s['labels_prompted_per_episode'], '{:.1f}')} labels prompted ({f(s['labels_per_call'], '{:.1f}')} per call), "
        f"{f(s['encoder_passes_per_episode'], '{:.2f}')} image-encoder + {f(s['decoder_passes_per_episode'], '{:.1f}')} "
        f"prompt-decoder passes; {f(s['segmentation_pixels_per_episode'], '{:.0f}')} px, "
        f"{f(s['segmentation_seconds_per_episode'], '{:.4f}')} s wall",
        f"    (cost model: {s.get('cost_model', COST_MODEL)}; wall seconds are a segmenter's cost only for sam3)",
    ]
    return "\n".join(lines)


def with_summary(text: str, summary: dict[str, Any] | None, fmt: str) -> str:
    """``evaltool score`` output with the perception block: a ``perception`` key of the JSON, or the
    :func:`format_summary` lines after any other format; unchanged when ``summary`` is ``None``."""
    if summary is None:
        return text
    if fmt == "json":
        d = json.loads(text)
        d["perception"] = summary
        return json.dumps(d, indent=2)
    return f"{text}\n\n{format_summary(summary, relevance_caveat=RELEVANCE_CAVEAT)}"
