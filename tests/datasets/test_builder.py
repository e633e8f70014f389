"""The benchmark builder on small manifests: VLN-CE files, grounding, gt scoring, cache, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from evaltool.data.trajectory import Trajectory
from evaltool.datasets.builder import DEFAULT_MANIFEST_DIR, build_datasets, list_datasets
from evaltool.datasets.manifest import find_manifests, parse_manifest
from evaltool.errors import ConfigError
from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
from evaltool.scenes.resolve import open_scene
from evaltool.scoring import ScoreOptions, score

SMALL = {
    "tiny-r2r": {"style": "r2r", "preset": "r2r", "layout": {"min_rooms": 5, "max_rooms": 7},
                 "split": {"seeds": [11, 13], "episodes_per_scene": 3, "geodesic_range": [7.0, 12.0],
                           "sub_instructions": [2, 4], "via_landmarks": [0, 1]}},
    "tiny-rxr": {"style": "rxr", "preset": "rxr", "layout": {"min_rooms": 6, "max_rooms": 7},
                 "split": {"seeds": [21, 22], "episodes_per_scene": 3, "geodesic_range": [8.0, 16.0],
                           "sub_instructions": [4, 8], "via_landmarks": [1, 2]}},
}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    for name, m in SMALL.items():
        doc = {"name": name, "generator_version": "1.0.0", "style": m["style"], "preset": m["preset"],
               "layout": m["layout"], "splits": {"val_unseen": m["split"]}}
        (root / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    results = build_datasets(manifest_dir=root, out_root=root / "build")
    return root, {r.benchmark: r for r in results}


def _load(result):
    eps = read_episodes(result.episodes_path)
    return attach_gt(eps, read_gt(result.gt_path), gt_path=result.gt_path)


def test_splits_are_vlnce_files_with_grounded_sub_instructions(built):
    root, results = built
    for name, r in results.items():
        spec = SMALL[name]["split"]
        eps = _load(r)
        assert len(eps) == r.report["episodes"] >= 3
        assert r.episodes_path.name == "val_unseen.json.gz" and r.gt_path.name == "val_unseen_gt.json.gz"
        scenes = {}
        for ep in eps:
            assert ep.scene_id.startswith(f"gen/{name}/scene_") and ep.split == "val_unseen"
            lo, hi = spec["geodesic_range"]
            assert lo <= ep.info["geodesic_distance"] <= hi
            assert spec["sub_instructions"][0] <= len(ep.sub_instructions) <= spec["sub_instructions"][1]
            assert ep.goals[0].radius == 3.0
            np.testing.assert_allclose(ep.reference_path[0], ep.start_position)
            np.testing.assert_allclose(ep.reference_path[-1], ep.goals[0].position)
            scene = scenes.setdefault(ep.scene_id, open_scene(ep.scene_id, root / "build"))
            for sub in ep.sub_instructions:
                assert sub.landmark_ids, sub.text
                for oid, cat in zip(sub.landmark_ids, sub.landmarks, strict=True):
                    assert scene.objects[int(oid)].category == cat
            assert {lm.object_id for lm in ep.landmarks} == {i for s in ep.sub_instructions for i in s.landmark_ids}
            gt = ep.gt_locations
            np.testing.assert_allclose(gt[0], ep.start_position, atol=1e-6)
            step = np.linalg.norm(np.diff(gt, axis=0), axis=1)
            assert step.max() <= 0.25 + 1e-6 and np.median(step) == pytest.approx(0.25, abs=1e-6)
            assert np.linalg.norm((gt[-1] - ep.goals[0].position)[[0, 2]]) < 0.3
        if SMALL[name]["style"] == "rxr":
            assert all(ep.instruction.language == "en-US" and ep.instruction.instruction_id for ep in eps)
            assert any(" on your " in ep.instruction.text for ep in eps)  # "the grey couch on your right"


def test_gt_actions_end_in_stop(built):
    _, results = built
    for r in results.values():
        for entry in read_gt(r.gt_path).values():
            assert entry["actions"][-1] == 0 and 0 not in entry["actions"][:-1]
            assert entry["actions"].count(1) == entry["forward_steps"] == len(entry["locations"]) - 1


def test_gt_locations_score_sr_1_ndtw_1(built):
    _, results = built
    for r in results.values():
        eps = _load(r)
        preds = {e.episode_id: Trajectory(e.episode_id, e.gt_locations, stop_called=True) for e in eps}
        res = score(eps, preds, ScoreOptions(n_boot=10))
        assert res.metrics["sr"] == 1.0
        assert res.metrics["ndtw"] == pytest.approx(1.0)


def test_second_build_is_cached_and_forced_rebuild_is_identical(built):
    root, results = built
    before = {n: (r.episodes_path.read_bytes(), r.gt_path.read_bytes()) for n, r in results.items()}
    again = build_datasets(manifest_dir=root, out_root=root / "build", benchmark="tiny-rxr")
    assert [a.built for a in again] == [False]
    forced = build_datasets(manifest_dir=root, out_root=root / "build", benchmark="tiny-rxr", force=True)
    assert forced[0].built
    assert (forced[0].episodes_path.read_bytes(), forced[0].gt_path.read_bytes()) == before["tiny-rxr"]
    assert any("built, " in line for line in list_datasets(manifest_dir=root, out_root=root / "build"))


def test_report_counts_rejections(built):
    _, results = built
    for r in results.values():
        rep = r.report
        assert rep["candidates"] == rep["episodes"] + sum(v for k, v in rep["rejections"].items() if k != "scene ran out of attempts")
        assert rep["generator_version"] == "1.0.0" and rep["scenes"] == len(rep["per_scene"])


def test_repo_manifests_define_the_default_benchmark():
    manifests = find_manifests(DEFAULT_MANIFEST_DIR)
    assert {"gen-r2r", "gen-rxr"} <= set(manifests)
    total = 0
    for m in manifests.values():
        for spec in m.splits.values():
            assert len(spec.scene_seeds) >= 10
            total += len(spec.scene_seeds) * spec.episodes_per_scene * spec.default
        seeds = [set(s.scene_seeds) for s in m.splits.values()]
        assert not set.intersection(*seeds)  # held-out scenes
    assert total >= 200


def test_overlapping_seed_ranges_are_refused():
    doc = {"name": "x", "generator_version": "1.0.0", "style": "r2r", "preset": "r2r", "splits": {
        "a": {"seeds": [0, 10], "episodes_per_scene": 1, "geodesic_range": [1, 2], "sub_instructions": [1, 2]},
        "b": {"seeds": [5, 15], "episodes_per_scene": 1, "geodesic_range": [1, 2], "sub_instructions": [1, 2]}}}
    with pytest.raises(ConfigError, match="overlaps"):
        parse_manifest(doc, path="x.yaml")


def test_unknown_benchmark_is_a_clear_error(built):
    root, _ = built
    with pytest.raises(ConfigError, match="unknown benchmark 'nope'"):
        build_datasets(manifest_dir=root, benchmark="nope")


def test_cli_list_and_build_up_to_date(built, capsys):
    from evaltool.cli.main import main

    root, _ = built
    assert main(["datasets", "--manifests", str(root), "list"]) == 0
    assert "tiny-r2r" in capsys.readouterr().out
    assert main(["datasets", "--manifests", str(root), "build", "--benchmark", "tiny-r2r"]) == 0
    assert "up to date" in capsys.readouterr().out
    assert main(["datasets", "--manifests", str(root), "build", "--benchmark", "nope"]) == 2


def test_a_scene_file_the_builder_did_not_write_is_never_overwritten(tmp_path):
    from evaltool.datasets.builder import ensure_scene
    from evaltool.datasets.manifest import BenchmarkManifest

    m = SMALL["tiny-r2r"]
    doc = {"name": "tiny-r2r", "generator_version": "1.0.0", "style": "r2r", "preset": "r2r", "layout": m["layout"],
           "splits": {"val_unseen": m["split"]}}
    (tmp_path / "tiny-r2r.yaml").write_text(yaml.safe_dump(doc))
    manifest = find_manifests(tmp_path)["tiny-r2r"]
    assert isinstance(manifest, BenchmarkManifest)
    scenes = tmp_path / "build" / "tiny-r2r" / "scenes"
    scenes.mkdir(parents=True)
    mine = scenes / "scene_00011.glb"
    mine.write_bytes(b"my own scan, not a generated apartment")
    with pytest.raises(ConfigError, match="scene_00011.glb exists but was not written by `evaltool datasets build`"):
        build_datasets(manifest_dir=tmp_path, out_root=tmp_path / "build")
    assert mine.read_bytes() == b"my own scan, not a generated apartment"
    (scenes / "scene_00011.objects.json").write_text('{"objects": []}')  # a sidecar without the stamp: still not ours
    with pytest.raises(ConfigError, match="has no generator stamp"):
        ensure_scene(manifest, 11, scenes)
    scene = ensure_scene(manifest, 11, scenes, force=True)  # --force replaces it
    assert len(scene.faces) > 0 and mine.read_bytes() != b"my own scan, not a generated apartment"
    assert ensure_scene(manifest, 11, scenes).scene_id == scene.scene_id  # now the builder's: reused
