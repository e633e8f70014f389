"""Benchmark sizes: the splits at a size, their seeds and cache keys, and a sized build of the tiny
benchmark drawn from the same stream as its default build (the shipped ``large`` size is checked by
its numbers; building it takes minutes, docs/datasets.md)."""

from __future__ import annotations

import shutil

import pytest

from evaltool.datasets.builder import DEFAULT_MANIFEST_DIR, build_datasets, cache_key, list_datasets
from evaltool.datasets.manifest import find_manifests
from evaltool.datasets.sizes import sized_splits, split_folder, split_label
from evaltool.errors import ConfigError
from tests.runs.bench import build_tiny, load_tiny


def test_the_shipped_large_size_is_the_paper_resolution_size():
    for name, m in find_manifests(DEFAULT_MANIFEST_DIR).items():
        large = sized_splits(m, "large")
        val = large["val_unseen"]
        scenes = val.seeds[1] - val.seeds[0]
        assert scenes >= 60 and scenes * val.episodes_per_scene >= 1200, name
        # the default split's scenes are the first of the large one's; every other setting is the same
        base = m.splits["val_unseen"]
        assert val.seeds[0] == base.seeds[0] and val.seeds[1] > base.seeds[1]
        assert (val.geodesic_range, val.sub_instructions, val.via_landmarks, val.wording) == \
            (base.geodesic_range, base.sub_instructions, base.via_landmarks, base.wording)
        assert large["test"].wording == "heldout"
        assert sized_splits(m, "default") == m.splits


def test_custom_sizes_and_cache_keys():
    m = find_manifests(DEFAULT_MANIFEST_DIR)["gen-r2r"]
    at = sized_splits(m, "40x15")
    assert at["val_unseen"].seeds == (1000, 1040) and at["test"].seeds == (9000, 9040)
    assert {s.episodes_per_scene for s in at.values()} == {15}
    default_key = cache_key(m, "val_unseen")
    assert cache_key(m, "val_unseen", m.splits["val_unseen"]) == default_key  # the default size's key is today's
    key = cache_key(m, "val_unseen", at["val_unseen"])
    assert key != default_key and ":val_unseen@1000-1040x15:" in key
    # a size equal to the default one is the same dataset
    assert cache_key(m, "val_unseen", sized_splits(m, "10x12")["val_unseen"]) == default_key
    assert split_folder(DEFAULT_MANIFEST_DIR, "val_unseen", "40x15").parts[-3:] == ("sizes", "40x15", "val_unseen")
    assert split_label("gen-r2r", "val_unseen", "large") == "gen-r2r/val_unseen@large"
    assert split_label("gen-r2r", "val_unseen", "default") == "gen-r2r/val_unseen"


def test_a_size_reaching_a_held_out_split_is_refused():
    m = find_manifests(DEFAULT_MANIFEST_DIR)["gen-r2r"]
    with pytest.raises(ConfigError, match=r"split val_unseen's seeds \[1000, 9001\) overlap split test's \[9000, 9010\)"):
        sized_splits(m, "8001x1")


@pytest.fixture(scope="module")
def sized(tmp_path_factory):
    """The tiny benchmark (one scene, four episodes) built at its default size and at 2x5."""
    mdir, out, default = build_tiny(tmp_path_factory.mktemp("sized"))
    (big,) = build_datasets(benchmark="test-tiny", split="val_unseen", manifest_dir=mdir, out_root=out, size="2x5")
    return mdir, out, default, big


def test_a_sized_split_continues_the_default_ones_stream(sized):
    _, out, default, big = sized
    assert big.episodes_path == out / "test-tiny" / "sizes" / "2x5" / "val_unseen" / "val_unseen.json.gz"
    assert big.report["size"] == "2x5" and big.report["scenes"] == 2 and big.report["seeds"] == [1000, 1002]
    assert big.report["episodes_requested"] == 10 and big.report["episodes"] >= 9
    assert ":val_unseen@1000-1002x5:" in big.report["cache_key"] and default.report["size"] == "default"
    small, large = load_tiny(default), load_tiny(big)
    assert {e.scene_id for e in large} == {"gen/test-tiny/scene_01000.glb", "gen/test-tiny/scene_01001.glb"}
    # scene 1000's first four episodes are the default split's four: the same draws, the same ids
    for a, b in zip(small, large[:4], strict=True):
        assert (a.episode_id, a.instruction.text, a.start_position.tolist(), a.gt_locations.tolist()) == \
            (b.episode_id, b.instruction.text, b.start_position.tolist(), b.gt_locations.tolist())
    assert large[4].scene_id == "gen/test-tiny/scene_01000.glb" and large[4].instruction.text != large[3].instruction.text
    assert [e.episode_id for e in large] == [str(i) for i in range(1, len(large) + 1)]


def test_sizes_are_cached_rebuilt_identically_and_listed(sized, tmp_path):
    mdir, out, default, big = sized
    copy = tmp_path / "build"
    shutil.copytree(out, copy)
    (again,) = build_datasets(benchmark="test-tiny", split="val_unseen", manifest_dir=mdir, out_root=copy, size="2x5")
    assert not again.built
    (forced,) = build_datasets(benchmark="test-tiny", split="val_unseen", manifest_dir=mdir, out_root=copy,
                               size="2x5", force=True)
    assert forced.built and forced.episodes_path.read_bytes() == big.episodes_path.read_bytes()
    assert forced.gt_path.read_bytes() == big.gt_path.read_bytes()
    (same,) = build_datasets(benchmark="test-tiny", split="val_unseen", manifest_dir=mdir, out_root=copy)
    assert not same.built and same.episodes_path.read_bytes() == default.episodes_path.read_bytes()
    lines = list_datasets(manifest_dir=mdir, out_root=copy, size="2x5")
    assert "  val_unseen (size 2x5): seeds [1000, 1002), 5 episodes/scene: built, " in "\n".join(lines)
    assert any(line.startswith("  val_unseen: seeds [1000, 1001), 4 episodes/scene") and line.endswith("built, 4 episodes")
               for line in list_datasets(manifest_dir=mdir, out_root=copy))
