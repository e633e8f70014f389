"""What an instruction manager extracts, measured: on real text (share with a landmark, sub-goal
counts, frequent labels) and against a benchmark's gold landmark labels (precision / recall).

Agreement is pooled over episodes: per episode the extracted labels (a multiset over all sub-goals)
are matched to the gold labels (the multiset of every gold sub-instruction's categories); true
positives are the multiset intersection. Numpy and stdlib only.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass


@dataclass(frozen=True)
class TextStats:
    """Attributes:
    instructions: instructions decomposed (count).
    with_landmark: share with at least one landmark label (0-1).
    subgoal_counts: number of sub-goals -> instructions.
    top_labels: (label, occurrences) most frequent first.
    """

    instructions: int
    with_landmark: float
    subgoal_counts: dict[int, int]
    top_labels: list[tuple[str, int]]


def text_stats(manager, texts, top: int = 30) -> TextStats:
    """Decompose every text with ``manager`` (no ground truth) and count."""
    labels: Counter = Counter()
    counts: Counter = Counter()
    with_lm = 0
    n = 0
    for text in texts:
        goals = manager.decompose(text)
        n += 1
        counts[len(goals)] += 1
        found = [lab for g in goals for lab in g.landmarks]
        with_lm += bool(found)
        labels.update(found)
    return TextStats(n, with_lm / n if n else 0.0, dict(sorted(counts.items())), labels.most_common(top))


@dataclass(frozen=True)
class Agreement:
    """Attributes:
    episodes: episodes compared (count).
    true_positive, extracted, gold: pooled label counts.
    precision, recall: true_positive / extracted, true_positive / gold (0-1).
    missed, spurious: the most frequent gold labels not extracted and extracted labels not gold.
    """

    episodes: int
    true_positive: int
    extracted: int
    gold: int
    precision: float
    recall: float
    missed: list[tuple[str, int]]
    spurious: list[tuple[str, int]]


def label_agreement(manager, episodes, top: int = 10) -> Agreement:
    """Precision / recall of ``manager``'s labels against each episode's gold sub-instruction labels."""
    tp = ex = gd = 0
    missed: Counter = Counter()
    spurious: Counter = Counter()
    for ep in episodes:
        got = Counter(lab for g in manager.decompose(ep.instruction.text) for lab in g.landmarks)
        want = Counter(lab for s in ep.sub_instructions for lab in s.landmarks)
        hit = got & want
        tp += sum(hit.values())
        ex += sum(got.values())
        gd += sum(want.values())
        missed.update(want - got)
        spurious.update(got - want)
    return Agreement(len(episodes), tp, ex, gd, tp / ex if ex else 0.0, tp / gd if gd else 0.0,
                     missed.most_common(top), spurious.most_common(top))
