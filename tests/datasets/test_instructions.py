"""The instruction template banks: test splits are worded from a held-out bank val_unseen never uses."""

from __future__ import annotations

import re
import string

import numpy as np
import pytest

from evaltool.datasets.builder import DEFAULT_MANIFEST_DIR, cache_key
from evaltool.datasets.instructions import (
    HELDOUT_RXR_PREFIX,
    HELDOUT_TEMPLATES,
    RXR_PREFIX,
    TEMPLATE_BANKS,
    TEMPLATES,
    WORDING_VERSION,
    InstructionConfig,
    RouteDescriber,
)
from evaltool.datasets.manifest import find_manifests, parse_manifest
from evaltool.errors import ConfigError
from tests.sim.factories import box_room


def _words(bank, prefixes) -> set[str]:
    text = " ".join(t for ts in bank.values() for t in ts) + " " + " ".join(prefixes)
    return set(re.findall(r"[a-z]+", re.sub(r"\{\w+\}", " ", text.lower())))


def test_heldout_bank_shares_no_verb_or_relation_word_with_dev():
    shared = _words(TEMPLATES, RXR_PREFIX) & _words(HELDOUT_TEMPLATES, HELDOUT_RXR_PREFIX)
    assert shared <= {"the", "a", "and"}, shared


def test_banks_cover_the_same_events_with_the_same_fields():
    fields = lambda t: {f for _, f, _, _ in string.Formatter().parse(t) if f}  # noqa: E731
    assert set(TEMPLATES) == set(HELDOUT_TEMPLATES)
    for kind in TEMPLATES:
        assert len(HELDOUT_TEMPLATES[kind]) >= 2
        assert {frozenset(fields(t)) for t in TEMPLATES[kind]} == {frozenset(fields(t)) for t in HELDOUT_TEMPLATES[kind]}, kind


@pytest.mark.parametrize("wording,bank", [("dev", TEMPLATES), ("heldout", HELDOUT_TEMPLATES)])
def test_describer_words_from_its_bank(wording, bank):
    d = RouteDescriber(box_room(), "r2r", np.random.default_rng(0), InstructionConfig(), wording)
    picks = {d._pick("stop") for _ in range(40)}
    assert picks <= set(bank["stop"]) and len(picks) > 1


def _doc(**split):
    return {"name": "x", "generator_version": "1.0.0", "style": "r2r", "preset": "r2r",
            "splits": {"test": {"seeds": [1, 2], "episodes_per_scene": 1, "geodesic_range": [1.0, 2.0],
                                "sub_instructions": [1, 2], **split}}}


def test_wording_is_validated_and_in_the_cache_key():
    with pytest.raises(ConfigError, match="wording 'secret'"):
        parse_manifest(_doc(wording="secret"), path="x.yaml")
    dev, held = parse_manifest(_doc()), parse_manifest(_doc(wording="heldout"))
    assert dev.splits["test"].wording == "dev" and held.splits["test"].wording == "heldout"
    assert cache_key(dev, "test") != cache_key(held, "test")
    assert cache_key(dev, "test").endswith(f":w{WORDING_VERSION}")
    assert set(TEMPLATE_BANKS) == {"dev", "heldout"}


def test_shipped_benchmarks_word_test_from_the_heldout_bank():
    manifests = find_manifests(DEFAULT_MANIFEST_DIR)
    for name in ("gen-r2r", "gen-rxr"):
        splits = manifests[name].splits
        assert splits["test"].wording == "heldout" and splits["val_unseen"].wording == "dev"
