"""What an instruction manager extracts, measured: on real text (share with a landmark, sub-goal
counts, frequent labels), against a benchmark's gold landmark labels and against a hand-annotated set
of real instructions (precision / recall).

Agreement is pooled over episodes. Against a benchmark (:func:`label_agreement`) the extracted labels
of an episode (a multiset over all sub-goals) are matched to the gold labels (the multiset of every
gold sub-instruction's categories); true positives are the multiset intersection. Against an annotated
set (:func:`annotated_agreement`) each instruction's distinct labels are matched to its annotated
landmarks, where one landmark may be spelled several ways and some nouns are optional. Numpy and
stdlib only.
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
    tally = _Tally()
    for ep in episodes:
        got = Counter(lab for g in manager.decompose(ep.instruction.text) for lab in g.landmarks)
        want = Counter(lab for s in ep.sub_instructions for lab in s.landmarks)
        tally.add(sum((got & want).values()), got - want, want - got)
    return tally.agreement(len(episodes), top)


@dataclass(frozen=True)
class Annotated:
    """One hand-annotated instruction.

    Attributes:
        text: the instruction.
        landmarks: one tuple of accepted spellings per landmark (``("dining table", "dining room table")``).
        optional: labels that are neither a hit nor spurious when extracted, nor missed when not.
    """

    text: str
    landmarks: tuple[tuple[str, ...], ...]
    optional: frozenset[str] = frozenset()


def annotated_agreement(manager, records, top: int = 10) -> Agreement:
    """Precision / recall of ``manager``'s distinct labels per instruction against :class:`Annotated`
    records: an extracted label is a hit when it spells a not yet matched landmark, ignored when
    optional, else spurious; a landmark no label spells is missed (reported by its first spelling)."""
    tally = _Tally()
    for rec in records:
        got = dict.fromkeys(lab for g in manager.decompose(rec.text) for lab in g.landmarks)
        open_ = list(rec.landmarks)
        hits, spurious = 0, Counter()
        for lab in got:
            match = next((lm for lm in open_ if lab in lm), None)
            if match is not None:
                open_.remove(match)
                hits += 1
            elif lab not in rec.optional:
                spurious[lab] += 1
        tally.add(hits, spurious, Counter(lm[0] for lm in open_))
    return tally.agreement(len(records), top)


class _Tally:
    """Pooled hit / spurious / missed counts of an agreement."""

    def __init__(self):
        self.tp = self.fp = self.fn = 0
        self.missed: Counter = Counter()
        self.spurious: Counter = Counter()

    def add(self, hits: int, spurious: Counter, missed: Counter) -> None:
        self.tp += hits
        self.fp += sum(spurious.values())
        self.fn += sum(missed.values())
        self.spurious.update(spurious)
        self.missed.update(missed)

    def agreement(self, episodes: int, top: int) -> Agreement:
        ex, gd = self.tp + self.fp, self.tp + self.fn
        return Agreement(episodes, self.tp, ex, gd, self.tp / ex if ex else 0.0, self.tp / gd if gd else 0.0,
                         self.missed.most_common(top), self.spurious.most_common(top))
