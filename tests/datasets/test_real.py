"""The r2r-ce / rxr-ce benchmark source: VLN-CE files, the user's scans, skipped scans, map coverage."""

from __future__ import annotations

import pytest

from evaltool.datasets.real import navmap_coverage, open_real_benchmark
from evaltool.errors import ConfigError
from evaltool.sim.presets import get_preset
from tests.scenes.scans import r2r_ce_episode, write_mp3d_scan, write_r2r_ce_split

SCAN = "synthScan01"


@pytest.fixture()
def layout(tmp_path):
    scenes = tmp_path / "scene_datasets"
    write_mp3d_scan(scenes / "mp3d", SCAN)
    eps = [r2r_ce_episode(1, SCAN), r2r_ce_episode(2, "otherScan"), r2r_ce_episode(3, SCAN, start=(1.0, 0, -2.0)),
           r2r_ce_episode(4, "otherScan")]
    write_r2r_ce_split(tmp_path / "r2r", eps)
    return scenes, tmp_path / "r2r"


def test_missing_scans_are_listed_not_failed(layout):
    scenes, eps = layout
    src = open_real_benchmark("r2r-ce", "val_unseen", scenes, eps)
    assert [e.episode_id for e in src.episodes] == ["1", "2", "3", "4"]
    assert [e.episode_id for e in src.available] == ["1", "3"] and src.missing == {"otherScan": ["2", "4"]}
    assert [e.episode_id for e in src.select()] == ["1", "3"] and [e.episode_id for e in src.select(limit=1)] == ["1"]
    assert [e.episode_id for e in src.select(("3", "4"))] == ["3"] and src.skipped_in(("3", "4")) == {"otherScan": ["4"]}
    assert src.episodes[0].gt_locations is not None and src.report["preset"] == "r2r"
    # the mp3d/ folder itself is a valid root too
    assert [e.episode_id for e in open_real_benchmark("r2r-ce", "val_unseen", scenes / "mp3d", eps).available] == ["1", "3"]


def test_bad_selection_and_paths(layout, tmp_path):
    scenes, eps = layout
    src = open_real_benchmark("r2r-ce", "val_unseen", scenes, eps)
    with pytest.raises(ConfigError, match="unknown episode ids 99"):
        src.select(("99",))
    with pytest.raises(ConfigError, match=r"none of the 2 selected episodes has its scan .*otherScan"):
        src.select(("2", "4"))
    with pytest.raises(ConfigError, match="give --scenes-dir"):
        open_real_benchmark("r2r-ce", "val_unseen", None, eps)
    with pytest.raises(ConfigError, match="scenes dir is not a directory"):
        open_real_benchmark("r2r-ce", "val_unseen", tmp_path / "nope", eps)
    with pytest.raises(ConfigError, match=r"episode file not found .*val_seen\.json\.gz"):
        open_real_benchmark("r2r-ce", "val_seen", scenes, eps)


def test_coverage_is_full_with_habitats_transform_and_nil_without(layout):
    scenes, eps = layout
    src = open_real_benchmark("r2r-ce", "val_unseen", scenes, eps)
    cov = navmap_coverage(src.available, scenes, get_preset("r2r"))
    assert cov["overall"] == {"episodes": 2, "starts_on_map": 1.0, "goals_on_map": 1.0, "goals_reachable": 1.0}
    # the same points given in the file's z-up frame (a missing transform) land off the map
    raw = [r2r_ce_episode(5, SCAN, start=(0.6, 1.6, 0.0), goal=(5.3, 1.0, 0.0))]
    write_r2r_ce_split(eps.parent / "raw", raw)
    src = open_real_benchmark("r2r-ce", "val_unseen", scenes, eps.parent / "raw")
    cov = navmap_coverage(src.available, scenes, get_preset("r2r"))
    assert cov["overall"]["starts_on_map"] == 0.0 and cov["overall"]["goals_on_map"] == 0.0


def test_unloadable_scan_is_reported_per_scan(layout):
    scenes, eps = layout
    (scenes / "mp3d" / SCAN / f"{SCAN}.house").write_text("not a house\n")
    src = open_real_benchmark("r2r-ce", "val_unseen", scenes, eps)
    cov = navmap_coverage(src.available, scenes, get_preset("r2r"))
    assert "not an MP3D .house file" in cov["errors"][SCAN] and cov["overall"]["episodes"] == 0


def test_real_r2r_ce_val_unseen_without_scans_lists_all_11(shared_data, tmp_path):
    src = open_real_benchmark("r2r-ce", "val_unseen", tmp_path, shared_data / "r2r_ce")
    assert len(src.episodes) == 1839 and not src.available and len(src.missing) == 11
    assert sum(len(v) for v in src.missing.values()) == 1839
    with pytest.raises(ConfigError, match=r"none of the 1839 selected episodes has its scan .*\(11 scans needed"):
        src.select()


def test_rxr_ce_guide_file_names(tmp_path):
    import gzip
    import json

    scenes = tmp_path / "scenes"
    write_mp3d_scan(scenes / "mp3d", SCAN)
    ep = r2r_ce_episode(7, SCAN)
    ep["instruction"] = {"instruction_id": "77", "instruction_text": "walk to the bed", "language": "en-US"}
    d = tmp_path / "rxr" / "val_unseen"
    d.mkdir(parents=True)
    with gzip.open(d / "val_unseen_guide.json.gz", "wt") as fh:
        json.dump({"episodes": [ep]}, fh)
    with gzip.open(d / "val_unseen_guide_gt.json.gz", "wt") as fh:  # RxR-CE gt may be keyed by instruction id
        json.dump({"77": {"locations": ep["reference_path"], "actions": [1, 1, 0], "forward_steps": 2}}, fh)
    src = open_real_benchmark("rxr-ce", "val_unseen", scenes, tmp_path / "rxr")
    assert [e.episode_id for e in src.available] == ["7"] and src.report["preset"] == "rxr"
    assert src.episodes[0].instruction.language == "en-US"
