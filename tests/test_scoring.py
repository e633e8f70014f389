"""score_files end to end on an RxR-CE-shaped split: instruction ids, role-named gt, JSON-lines predictions."""

import gzip
import json
import math

import pytest

from evaltool.errors import DataError
from evaltool.scoring import ScoreOptions, score_files


def _rxr_files(tmp_path):
    episodes, gt = [], {}
    for i in range(3):
        start, goal = [0.0, 0.0, 0.0], [0.0, 0.0, -6.0 - i]
        episodes.append({
            "episode_id": 100 + i, "trajectory_id": 7, "scene_id": "mp3d/a/a.glb",
            "start_position": start, "start_rotation": [0, 0, 0, 1],
            "goals": [{"position": goal, "radius": 3.0}],
            "instruction": {"instruction_id": str(500 + i), "instruction_text": "walk ahead", "language": "en-IN",
                            "annotator_id": "12", "edit_distance": 0.07,
                            "timed_instruction": [{"word": "walk", "start_time": 0.1, "end_time": 0.4}]},
            "reference_path": [start, goal],
        })
        locs = [[0.0, 0.0, -0.25 * k] for k in range(int((6 + i) / 0.25) + 1)]
        gt[str(500 + i)] = {"locations": locs, "actions": [1] * (len(locs) - 1) + [0], "forward_steps": len(locs) - 1}
    ep = tmp_path / "val_unseen_guide.json.gz"
    ep.write_bytes(gzip.compress(json.dumps({"episodes": episodes}).encode()))
    gt_path = tmp_path / "val_unseen_guide_gt.json.gz"
    gt_path.write_bytes(gzip.compress(json.dumps(gt).encode()))
    return ep, gt_path


def test_rxr_split_scored_from_json_lines(tmp_path):
    ep, gt = _rxr_files(tmp_path)
    pred = tmp_path / "pred.jsonl"
    pred.write_text(
        '{"instruction_id": "500", "path": [[0, 0, 0], [0, 0, -3], [0, 0, -6]]}\n'
        '{"instruction_id": "501", "path": [[0, 0, 0], [0, 0, -2]]}\n'
        '{"instruction_id": "502", "path": [[0, 0, 0], [3, 0, 0], [0, 0, -8]]}\n'
    )
    result = score_files(ep, gt, [pred], ScoreOptions(n_boot=20))
    rows = {r.episode_id: r.metrics for r in result.per_episode}
    # 3 path points against 25 gt points 0.25 m apart: each gt point warps to its nearest path point,
    # DTW = 5.25 + 1.5 + 7.5 + 3.75 = 18 m, nDTW = exp(-18 / (25 * 3))
    assert rows["100"]["sr"] == 1.0 and rows["100"]["ndtw"] == pytest.approx(math.exp(-0.24), rel=1e-12)
    assert rows["101"]["sr"] == 0.0 and rows["101"]["ne"] == pytest.approx(5.0)
    assert rows["102"]["sr"] == 1.0 and rows["102"]["spl"] == pytest.approx(8.0 / (3.0 + 73 ** 0.5))
    assert result.notes[0] == "prediction format: rxr-jsonl"


def test_json_lines_with_an_unknown_instruction(tmp_path):
    ep, gt = _rxr_files(tmp_path)
    pred = tmp_path / "pred.jsonl"
    pred.write_text('{"instruction_id": "999", "path": [[0, 0, 0]]}\n')
    with pytest.raises(DataError, match="unknown instruction_ids: 999"):
        score_files(ep, gt, [pred], ScoreOptions(n_boot=20))


def test_notes_only_for_the_metrics_reported(tmp_path):
    """The Euclidean note comes with the metrics the distance decides, the d0 note with SPL."""
    ep, gt = _rxr_files(tmp_path)
    pred = tmp_path / "pred.jsonl"
    pred.write_text("".join(f'{{"instruction_id": "{500 + i}", "path": [[0, 0, 0], [2, 0, 0], [0, 0, -5]]}}\n' for i in range(3)))
    fidelity = score_files(ep, gt, [pred], ScoreOptions(n_boot=0, metrics=("ndtw", "cls")))
    assert fidelity.distance_note is None and not any("Euclidean" in n or "SPL d0" in n for n in fidelity.notes)
    full = score_files(ep, gt, [pred], ScoreOptions(n_boot=0))
    assert full.distance_note and full.distance_note in full.notes
    # these episodes carry no info.geodesic_distance: SPL falls back to the straight line, and says so
    assert full.d0 == "euclidean" and any(n.startswith("SPL d0: no episode has info.geodesic_distance") for n in full.notes)
    assert full.per_episode[0].metrics["spl"] == pytest.approx(6.0 / (2.0 + 29 ** 0.5))  # d0 6 m, PL 2 + sqrt(29) m
