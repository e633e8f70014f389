"""The rules manager measured: on every real R2R-CE instruction and against generated gold labels."""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import pytest

from evaltool.perception.instruction_stats import label_agreement, text_stats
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
    # measured: 75.0 % name at least one object landmark (rooms, doors and stairs are places, not queried)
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
