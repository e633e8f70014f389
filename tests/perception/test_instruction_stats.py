"""The rules manager measured: on every real R2R-CE instruction, against generated gold labels and
against a hand-annotated set of real R2R-CE val_seen instructions (``data/r2r_val_seen_landmarks.yaml``)."""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import pytest
import yaml

from evaltool.perception.instruction_stats import Annotated, annotated_agreement, label_agreement, text_stats
from evaltool.perception.instructions import INSTRUCTION_MANAGERS
from tests.runs.bench import load_tiny

RULES = INSTRUCTION_MANAGERS.get("rules")()


def _r2r_texts() -> list[str]:
    root = Path(os.environ.get("EVALTOOL_SHARED_DATA", Path(__file__).resolve().parents[3] / "shared" / "data")) / "r2r_ce"
    if not root.is_dir():
        pytest.skip(f"real R2R-CE data not found at {root} (set EVALTOOL_SHARED_DATA)")
    texts = []
    for split in ("val_seen", "val_unseen"):
        with gzip.open(root / split / f"{split}.json.gz", "rt") as f:
            texts += [e["instruction"]["instruction_text"] for e in json.load(f)["episodes"]]
    return texts


def test_rules_on_every_real_r2r_ce_instruction():
    texts = _r2r_texts()
    st = text_stats(RULES, texts)
    assert st.instructions == len(texts) == 2617
    # measured: 73.1 % name at least one object landmark (rooms, doors and stairs are places, not queried)
    assert 0.70 <= st.with_landmark <= 0.80
    assert sum(st.subgoal_counts.values()) == 2617 and max(st.subgoal_counts) >= 8
    labels = [lab for lab, _ in st.top_labels]
    assert labels[:4] == ["table", "bed", "chair", "couch"]
    assert not {"left", "right", "first", "top", "is", "door", "stairs", "kitchen", "hallway"} & set(labels)


def test_rules_labels_match_generated_gold(tiny_bench):
    _, _, build = tiny_bench
    a = label_agreement(RULES, load_tiny(build))
    assert a.episodes == 4 and a.gold > 0
    assert a.precision >= 0.9 and a.recall >= 0.9, (a.missed, a.spurious)


ANNOTATED = Path(__file__).parent / "data" / "r2r_val_seen_landmarks.yaml"


def _annotated(sample: str) -> list[Annotated]:
    doc = yaml.safe_load(ANNOTATED.read_text())
    return [Annotated(e["text"], tuple(tuple(lm.split("|")) for lm in e["landmarks"]), frozenset(e.get("optional", ())))
            for e in doc[sample]]


def test_annotated_set_is_real_val_seen_text():
    # the set's texts are the R2R-CE val_seen instructions of its episode ids (whitespace collapsed)
    root = Path(os.environ.get("EVALTOOL_SHARED_DATA", Path(__file__).resolve().parents[3] / "shared" / "data")) / "r2r_ce"
    if not root.is_dir():
        pytest.skip(f"real R2R-CE data not found at {root} (set EVALTOOL_SHARED_DATA)")
    with gzip.open(root / "val_seen" / "val_seen.json.gz", "rt") as f:
        real = {int(e["episode_id"]): " ".join(e["instruction"]["instruction_text"].split()) for e in json.load(f)["episodes"]}
    doc = yaml.safe_load(ANNOTATED.read_text())
    ids = [e["episode_id"] for e in doc["episodes"] + doc["held_out"]]
    assert len(doc["episodes"]) >= 60 and len(doc["held_out"]) >= 30 and len(set(ids)) == len(ids)
    assert all(real[e["episode_id"]] == e["text"] for e in doc["episodes"] + doc["held_out"])


@pytest.mark.parametrize(("sample", "episodes", "gold"), [
    ("episodes", 64, 86),  # measured: precision 84/86 = 0.977, recall 84/86 = 0.977 (the fixes' development set)
    ("held_out", 30, 39),  # measured once after the fixes: precision 37/39 = 0.949, recall 37/39 = 0.949
])
def test_rules_labels_on_annotated_real_val_seen_instructions(sample, episodes, gold):
    a = annotated_agreement(RULES, _annotated(sample))
    assert a.episodes == episodes and a.gold == gold
    assert a.precision >= 0.9 and a.recall >= 0.9, (a.missed, a.spurious)


def test_annotated_agreement_counts_spellings_once_and_ignores_optional():
    rec = Annotated("Walk past the dining room table and the picture of a sailboat. Stop at the bed.",
                    (("dining table", "dining room table"), ("picture",), ("lamp",)), frozenset({"sailboat"}))
    a = annotated_agreement(RULES, [rec])
    # extracted: dining room table (hit), picture (hit), sailboat (optional), bed (spurious); lamp missed
    assert (a.true_positive, a.extracted, a.gold) == (2, 3, 3)
    assert a.missed == [("lamp", 1)] and a.spurious == [("bed", 1)]
