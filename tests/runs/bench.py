"""A tiny generated benchmark for the run tests: one apartment, four short episodes (built in seconds)."""

from __future__ import annotations

from pathlib import Path

MANIFEST = """\
name: test-tiny
description: tests only, one apartment, short paths
generator_version: "1.0.0"
style: r2r
preset: r2r
layout:
  min_rooms: 4
  max_rooms: 5
splits:
  val_unseen:
    seeds: [1000, 1001]
    episodes_per_scene: 4
    geodesic_range: [4.0, 7.0]
    sub_instructions: [2, 3]
    via_landmarks: [0, 0]
"""


def build_tiny(root: Path):
    """(manifest dir, datasets root, SplitBuild) of the tiny benchmark under ``root``."""
    from evaltool.datasets.builder import build_datasets

    mdir = root / "manifests"
    mdir.mkdir(parents=True, exist_ok=True)
    (mdir / "test-tiny.yaml").write_text(MANIFEST)
    out = root / "build"
    (build,) = build_datasets(benchmark="test-tiny", split="val_unseen", manifest_dir=mdir, out_root=out)
    return mdir, out, build


def load_tiny(build):
    from evaltool.io.vlnce import attach_gt, read_episodes, read_gt

    return attach_gt(read_episodes(build.episodes_path), read_gt(build.gt_path), gt_path=build.gt_path)
