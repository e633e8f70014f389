"""Perception metrics: trigger precision / recall, landmark localization error, perception cost.

Computed from per-decision records, so the same functions score a run's per-episode rows and its
episode logs (:func:`evaltool.logs.scoring.load_perception`); they never touch the simulator.

- A trigger is correct when it fired and some queried object was visible and relevant to the active
  sub-instruction (a gold landmark of an active label not yet reliably localized); a correct trigger
  was possible at a decision when such an object was visible. Precision = correct / fired, recall =
  correct / possible, pooled over decisions (ratio of sums over all episodes); the 95 % interval
  resamples episodes (bootstrap, seeded).
- Localization: each memory entry is matched to the nearest gold landmark of its label within
  ``match_radius`` (m; default :data:`MATCH_RADIUS`); its error is that distance (mean and median over
  matched entries). A queried gold landmark (its category was an active label) that no entry matched
  was never localized; the share of those is reported. Entries with no such match are counted.
- Cost: segmentation calls, pixels passed in and wall seconds, per episode (means).

Numpy and stdlib only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: an entry farther than this from every gold landmark of its label matches none (m)
MATCH_RADIUS = 3.0


@dataclass(frozen=True)
class GoldLandmark:
    """A landmark the benchmark annotates: object id, category, centre (3,) m."""

    object_id: str
    category: str
    centre: np.ndarray


@dataclass(frozen=True)
class PerceptionEpisode:
    """One episode's perception records.

    Attributes:
        fired: (D,) bool, the trigger fired at each decision.
        possible: (D,) bool, a correct trigger was possible (``None``: no ground truth was recorded).
        calls, pixels, seconds: segmentation cost (count, pixels, s).
        entries: (label, centre (3,)) of every memory entry's last state.
        gold: the episode's gold landmarks.
        queried: labels that were active at some decision.
    """

    episode_id: str
    fired: np.ndarray
    possible: np.ndarray | None
    calls: int = 0
    pixels: int = 0
    seconds: float = 0.0
    entries: tuple[tuple[str, np.ndarray], ...] = ()
    gold: tuple[GoldLandmark, ...] = ()
    queried: frozenset[str] = field(default_factory=frozenset)


def from_block(episode_id: str, block: dict[str, Any]) -> PerceptionEpisode:
    """A per-episode row's ``perception`` block (``Grounding.summary`` plus ``gold_landmarks``)."""
    decisions = block.get("decisions") or []
    rel = [d.get("relevant") for d in decisions]
    possible = None if any(r is None for r in rel) else np.array([bool(r) for r in rel], dtype=bool)
    gold = tuple(GoldLandmark(str(g["id"]), str(g["category"]), np.asarray(g["center"], float))
                 for g in block.get("gold_landmarks") or ())
    entries = tuple((str(e["label"]), np.asarray(e["center"], float)) for e in block.get("landmarks") or ())
    queried = frozenset(lab for d in decisions for lab in d.get("active") or ())
    return PerceptionEpisode(str(episode_id), np.array([bool(d["fired"]) for d in decisions], dtype=bool), possible,
                             int(block.get("segmentation_calls", 0)), int(block.get("segmentation_pixels", 0)),
                             float(block.get("segmentation_seconds", 0.0)), entries, gold, queried)


def match_entries(ep: PerceptionEpisode, match_radius: float = MATCH_RADIUS) -> tuple[np.ndarray, int, int, int]:
    """(errors of matched entries (m), unmatched entries, queried gold landmarks, never localized)."""
    errors, unmatched, hit = [], 0, set()
    for label, centre in ep.entries:
        cands = [(k, float(np.linalg.norm(g.centre - centre))) for k, g in enumerate(ep.gold) if g.category == label]
        cands = [c for c in cands if c[1] <= match_radius]
        if not cands:
            unmatched += 1
            continue
        k, d = min(cands, key=lambda c: c[1])
        errors.append(d)
        hit.add(k)
    queried = [k for k, g in enumerate(ep.gold) if g.category in ep.queried]
    never = sum(1 for k in queried if k not in hit)
    return np.asarray(errors, dtype=float), unmatched, len(queried), never


def _mean(a: np.ndarray) -> float | None:
    return float(a.mean()) if len(a) else None


def _ratio(num: np.ndarray, den: np.ndarray) -> float | None:
    d = float(den.sum())
    return float(num.sum()) / d if d > 0 else None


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


def summarize(episodes: list[PerceptionEpisode], *, n_boot: int = 1000, seed: int = 0,
              match_radius: float = MATCH_RADIUS) -> dict[str, Any]:
    """Pooled perception metrics of several episodes (module docstring), JSON-ready."""
    n = len(episodes)
    fired = np.array([int(e.fired.sum()) for e in episodes], dtype=float)
    has_truth = [e for e in episodes if e.possible is not None]
    correct = np.array([int((e.fired & e.possible).sum()) for e in has_truth], dtype=float)
    possible = np.array([int(e.possible.sum()) for e in has_truth], dtype=float)
    fired_t = np.array([int(e.fired.sum()) for e in has_truth], dtype=float)
    errs, unmatched, queried, never = [], 0, 0, 0
    for e in episodes:
        er, un, q, nv = match_entries(e, match_radius)
        errs.append(er)
        unmatched, queried, never = unmatched + un, queried + q, never + nv
    err = np.concatenate(errs) if errs else np.zeros(0)
    return {
        "episodes": n,
        "episodes_with_truth": len(has_truth),
        "decisions": int(sum(len(e.fired) for e in episodes)),
        "triggers": int(fired.sum()),
        "correct_triggers": int(correct.sum()),
        "possible_triggers": int(possible.sum()),
        "trigger_precision": _ratio(correct, fired_t),
        "trigger_recall": _ratio(correct, possible),
        "ci95": {"trigger_precision": _ratio_ci(correct, fired_t, n_boot, seed),
                 "trigger_recall": _ratio_ci(correct, possible, n_boot, seed + 1)},
        "localization_error_mean": _mean(err),
        "localization_error_median": float(np.median(err)) if len(err) else None,
        "matched_entries": int(len(err)),
        "unmatched_entries": int(unmatched),
        "queried_landmarks": int(queried),
        "never_localized_share": never / queried if queried else None,
        "segmentation_calls_per_episode": _mean(np.array([e.calls for e in episodes], float)),
        "segmentation_pixels_per_episode": _mean(np.array([e.pixels for e in episodes], float)),
        "segmentation_seconds_per_episode": _mean(np.array([e.seconds for e in episodes], float)),
        "match_radius_m": match_radius,
    }


def episode_metrics(ep: PerceptionEpisode) -> dict[str, Any]:
    """The per-episode row's perception metrics (no interval)."""
    s = summarize([ep], n_boot=0)
    keep = ("decisions", "triggers", "correct_triggers", "possible_triggers", "trigger_precision", "trigger_recall",
            "localization_error_mean", "localization_error_median", "matched_entries", "unmatched_entries",
            "queried_landmarks", "never_localized_share")
    return {**{k: s[k] for k in keep}, "segmentation_calls": ep.calls, "segmentation_pixels": ep.pixels,
            "segmentation_seconds": round(ep.seconds, 6)}


def format_summary(s: dict[str, Any]) -> str:
    """A few text lines for ``evaltool score``'s table output."""
    def f(v, fmt="{:.3f}"):
        return "n/a" if v is None else fmt.format(v)

    ci_p, ci_r = s["ci95"]["trigger_precision"], s["ci95"]["trigger_recall"]
    return "\n".join([
        f"perception ({s['episodes']} episodes, {s['decisions']} decisions)",
        f"  trigger precision {f(s['trigger_precision'])} [{f(ci_p[0])}, {f(ci_p[1])}]  "
        f"({s['correct_triggers']} correct of {s['triggers']} fired)",
        f"  trigger recall    {f(s['trigger_recall'])} [{f(ci_r[0])}, {f(ci_r[1])}]  "
        f"({s['correct_triggers']} of {s['possible_triggers']} possible)",
        f"  localization error mean {f(s['localization_error_mean'], '{:.3f} m')}, median "
        f"{f(s['localization_error_median'], '{:.3f} m')} ({s['matched_entries']} entries matched, "
        f"{s['unmatched_entries']} unmatched); never localized {f(s['never_localized_share'])} of "
        f"{s['queried_landmarks']} queried landmarks",
        f"  segmentation per episode: {f(s['segmentation_calls_per_episode'], '{:.2f}')} calls, "
        f"{f(s['segmentation_pixels_per_episode'], '{:.0f}')} px, {f(s['segmentation_seconds_per_episode'], '{:.4f}')} s",
    ])


def with_summary(text: str, summary: dict[str, Any] | None, fmt: str) -> str:
    """``evaltool score`` output with the perception block: a ``perception`` key of the JSON, or the
    :func:`format_summary` lines after any other format; unchanged when ``summary`` is ``None``."""
    import json

    if summary is None:
        return text
    if fmt == "json":
        d = json.loads(text)
        d["perception"] = summary
        return json.dumps(d, indent=2)
    return f"{text}\n\n{format_summary(summary)}"
