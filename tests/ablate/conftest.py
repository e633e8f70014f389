from __future__ import annotations

import pytest

MANIFEST = """\
name: test-two
description: tests only, two apartments, short paths
generator_version: "1.0.0"
style: r2r
preset: r2r
layout:
  min_rooms: 4
  max_rooms: 5
splits:
  val_unseen:
    seeds: [1000, 1002]
    episodes_per_scene: 3
    geodesic_range: [4.0, 7.0]
    sub_instructions: [2, 3]
    via_landmarks: [0, 0]
"""

TABLE = """\
table: tiny
title: Tiny table
base: {policy: sparsenav, policy_config: {decision_maker: oracle, semantic_scope: none}}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr, spl, ne]}]
default: ref
paper_source: "numbers made up for the test"
rows:
  - {name: local, set: {candidate_set: local}, run: {max_steps: 60}, paper: {sr: 0.291}}
  - {name: ref, run: {policy: reference}, paper: {sr: 0.5}}
  - {name: ref again, run: {policy: reference}}
"""

#: one row, the reference policy (no simulation of decisions): the cheapest table that runs episodes
REFERENCE_TABLE = """\
table: one
title: One run
base: {policy: reference}
splits: [{benchmark: test-two, split: val_unseen, metrics: [sr]}]
default: ref
paper_source: "made up"
rows:
  - {name: ref}
"""


@pytest.fixture(scope="session")
def two_bench(tmp_path_factory):
    """(manifest dir, datasets root) of a two-scene, six-episode generated benchmark."""
    from evaltool.datasets.builder import build_datasets

    root = tmp_path_factory.mktemp("two-bench")
    mdir = root / "manifests"
    mdir.mkdir()
    (mdir / "test-two.yaml").write_text(MANIFEST)
    build_datasets(benchmark="test-two", split="val_unseen", manifest_dir=mdir, out_root=root / "build")
    return mdir, root / "build"


def write_table(path, text: str = TABLE):
    path.write_text(text)
    return path
