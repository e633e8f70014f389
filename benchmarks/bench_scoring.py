"""Scoring benchmark (issue: foundation): all 1,839 real R2R-CE Val-Unseen episodes.

Prints, side by side in one run:
  1. the whole ``evaltool score`` process (wall time, best of 3),
  2. a process that only parses the same three files with the standard library,
  3. the metric core (all metrics over pre-read episodes) next to a plain pure-Python O(n*m) DTW over
     the same (path, reference) pairs.
Goals: (1) within 2x of (2); the metric core at least 20x faster than the pure-Python DTW.
The predictions replay the gt actions (turns repeat positions) with noise, stopping short of the goal
on every fifth episode, so that the metrics are not degenerate.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("EVALTOOL_SHARED_DATA", ROOT.parent / "shared" / "data"))


def make_predictions(gt: dict, path: Path) -> None:
    rng = np.random.default_rng(0)
    out = {}
    for k, v in gt.items():
        locs = np.array(v["locations"])
        noise = rng.normal(scale=0.15, size=locs.shape) * np.array([1, 0, 1])
        noise[0] = 0
        locs = locs + noise
        keep = len(locs) if int(k) % 5 else max(2, len(locs) // 2)
        recs, i = [{"position": locs[0].tolist(), "heading": 0.0, "stop": False}], 0
        for a in v["actions"]:
            if a == 1:
                i += 1
                if i >= keep:
                    break
            if a == 0:
                break
            recs.append({"position": locs[i].tolist(), "heading": 0.0, "stop": False})
        recs[-1]["stop"] = True
        out[k] = recs
    path.write_text(json.dumps(out))


def best_of(n: int, fn) -> float:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def python_dtw(P: list, R: list) -> float:
    """The plain textbook O(n*m) recurrence over a full table, ``math.dist`` for the point cost."""
    n, m = len(P), len(R)
    D = [[math.inf] * (m + 1) for _ in range(n + 1)]
    D[0][0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            D[i][j] = math.dist(P[i - 1], R[j - 1]) + min(D[i - 1][j], D[i][j - 1], D[i - 1][j - 1])
    return D[n][m]


def run_measured(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one child process (its own rusage, from ``os.wait4``)."""
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"{cmd[:4]} failed: {proc.stderr.read().decode()[-500:]}")
    return wall, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def scaled_files(ep_path: Path, gt_path: Path, pred_path: Path, factor: int, tmp: Path) -> tuple[Path, Path, Path]:
    """The three files with every episode repeated ``factor`` times under new ids (copy k of id i: i + k * 10^6)."""
    eps = json.loads(gzip.open(ep_path).read())
    gt = json.loads(gzip.open(gt_path).read())
    preds = json.loads(pred_path.read_text())
    out_eps, out_gt, out_pred = [], {}, {}
    for k in range(factor):
        for e in eps["episodes"]:
            out_eps.append({**e, "episode_id": int(e["episode_id"]) + k * 10**6})
        for key, v in gt.items():
            out_gt[str(int(key) + k * 10**6)] = v
        for key, v in preds.items():
            out_pred[str(int(key) + k * 10**6)] = v
    paths = (tmp / f"eps{factor}.json.gz", tmp / f"gt{factor}.json.gz", tmp / f"pred{factor}.json")
    with gzip.open(paths[0], "wt") as f:
        json.dump({**eps, "episodes": out_eps}, f)
    with gzip.open(paths[1], "wt") as f:
        json.dump(out_gt, f)
    paths[2].write_text(json.dumps(out_pred))
    return paths


def scaling(ep_path: Path, gt_path: Path, pred_path: Path, tmp: Path) -> None:
    """Time and peak RSS of the score process beside the parse-only process at 1x / 4x / 10x Val-Unseen."""
    print("\nscaling (episodes duplicated under new ids), best of 2 each; goal: time <= 2x, peak RSS <= 1.5x parse-only")
    print(f"  {'size':>5} {'episodes':>9} {'score s':>8} {'parse s':>8} {'ratio':>6} {'score MB':>9} {'parse MB':>9} {'ratio':>6}")
    for factor in (1, 4, 10):
        e, g, p = scaled_files(ep_path, gt_path, pred_path, factor, tmp) if factor > 1 else (ep_path, gt_path, pred_path)
        score_cmd = [sys.executable, "-m", "evaltool", "score", "--episodes", str(e), "--gt", str(g), "--predictions", str(p),
                     "--format", "json"]
        parse_cmd = [sys.executable, "-c", PARSE_ONLY, str(e), str(g), str(p)]
        runs = {"score": [], "parse": []}
        for _ in range(2):  # alternate so both see the same load
            runs["score"].append(run_measured(score_cmd))
            runs["parse"].append(run_measured(parse_cmd))
        ms = min(r[1] for r in runs["score"])
        mp = min(r[1] for r in runs["parse"])
        ts = min(r[0] for r in runs["score"])
        tp = min(r[0] for r in runs["parse"])
        print(f"  {factor:>4}x {factor * 1839:>9} {ts:>8.2f} {tp:>8.2f} {ts / tp:>6.2f} {ms:>9.0f} {mp:>9.0f} {ms / mp:>6.2f}")
        if factor > 1:
            for path in (e, g, p):
                path.unlink()


PARSE_ONLY = ("import gzip, json, sys\n"
              "json.load(gzip.open(sys.argv[1])); json.load(gzip.open(sys.argv[2])); json.load(open(sys.argv[3]))")


def main() -> int:
    ep_path = DATA / "r2r_ce" / "val_unseen" / "val_unseen.json.gz"
    gt_path = DATA / "r2r_ce" / "val_unseen" / "val_unseen_gt.json.gz"
    if not ep_path.exists():
        print(f"skipped: shared data not found at {DATA}")
        return 0
    gt = json.loads(gzip.open(gt_path).read())
    with tempfile.TemporaryDirectory() as tmp:
        pred_path = Path(tmp) / "pred.json"
        make_predictions(gt, pred_path)
        score_cmd = [sys.executable, "-m", "evaltool", "score", "--episodes", str(ep_path), "--gt", str(gt_path),
                     "--predictions", str(pred_path), "--format", "json"]
        parse_cmd = [sys.executable, "-c", PARSE_ONLY, str(ep_path), str(gt_path), str(pred_path)]
        t_score = best_of(5, lambda: subprocess.run(score_cmd, check=True, capture_output=True))
        t_parse = best_of(5, lambda: subprocess.run(parse_cmd, check=True, capture_output=True))
        result = json.loads(subprocess.run(score_cmd, check=True, capture_output=True, text=True).stdout)

        from evaltool.io.predictions import read_predictions
        from evaltool.io.vlnce import attach_gt, read_episodes, read_gt
        from evaltool.metrics.context import MetricContext
        from evaltool.metrics.distance import EuclideanDistance
        from evaltool.scoring import DEFAULT_METRICS, match_predictions

        episodes = attach_gt(read_episodes(ep_path), read_gt(gt_path), gt_path=gt_path)
        preds = read_predictions([pred_path]).trajectories
        eps, trajs = match_predictions(episodes, preds)

        def core():
            ctx = MetricContext(eps, trajs, EuclideanDistance())
            for name in DEFAULT_METRICS:
                ctx.value(name)

        t_core = best_of(5, core)

        from evaltool.metrics.dtw import path_reference_pass

        paths = [t.unique_positions() for t in trajs]
        refs = [e.gt_locations for e in eps]
        t_dtw = best_of(5, lambda: path_reference_pass(paths, refs))
        pairs = [(t.unique_positions().tolist(), e.gt_locations.tolist()) for e, t in zip(eps, trajs, strict=True)]
        t_py = best_of(1, lambda: [python_dtw(p, r) for p, r in pairs])
    cells = sum(len(p) * len(r) for p, r in pairs)
    print(f"episodes: {len(eps)}   DTW cells: {cells:,}   SR {result['metrics']['sr']:.3f}  nDTW {result['metrics']['ndtw']:.3f}")
    print(f"{'evaltool score process':<38}{t_score * 1000:9.1f} ms")
    print(f"{'parse-only process (stdlib json)':<38}{t_parse * 1000:9.1f} ms")
    print(f"  ratio score / parse-only: {t_score / t_parse:.2f}x   (goal <= 2x)")
    print(f"{'pure-Python O(n*m) DTW, same pairs':<38}{t_py * 1000:9.1f} ms")
    print(f"{'exact DTW core (+ CLS coverage)':<38}{t_dtw * 1000:9.1f} ms   {t_py / t_dtw:5.1f}x faster   (goal >= 20x)")
    print(f"{'metric core (all 10 metrics)':<38}{t_core * 1000:9.1f} ms   {t_py / t_core:5.1f}x faster")
    if "--no-scaling" not in sys.argv:
        with tempfile.TemporaryDirectory() as tmp:
            pred_path = Path(tmp) / "pred.json"
            make_predictions(gt, pred_path)
            scaling(ep_path, gt_path, pred_path, Path(tmp))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
