"""``evaltool plot RUN_DIR``: one top-down PNG per episode of a saved run folder.

The episodes come from the run's own benchmark split (its manifest's config, built again where missing:
the build is deterministic), the predicted paths from ``trajectories.jsonl``, the per-episode values
from ``per_episode.jsonl``, the navigable map from the scene where it can be loaded (else the picture
says it has no map). Drawing: :mod:`evaltool.reports.trajectory_plot`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from evaltool.data.pose import quaternion_to_heading
from evaltool.errors import ConfigError, DataError, EvaltoolError
from evaltool.io.outputs import check_output_dir, check_plain_name
from evaltool.io.run_files import TRAJECTORIES, read_per_episode, require_manifest
from evaltool.reports.trajectory_plot import (
    EpisodePicture,
    TopDownMap,
    draw_episode,
    is_episode_picture,
)
from evaltool.runs.config import RunConfig, load_run_config
from evaltool.runs.folder import read_trajectories
from evaltool.runs.runner import load_split
from evaltool.sim.render import Renderer
from evaltool.sim.scene_cache import SceneCache


def _run_config(root: Path, manifest: dict):
    config = manifest.get("config")
    if not isinstance(config, dict):
        raise DataError("the manifest has no run config: not a run folder of evaltool run / ablate", path=root / "manifest.json")
    keep = {k: v for k, v in config.items() if k in RunConfig.__dataclass_fields__ and k not in ("out", "overwrite", "record", "episodes", "limit")}
    return load_run_config(None, keep)


def _top_down(scenes, episode, radius: float, height: float) -> TopDownMap | None:
    """The navigable map of the episode's floor for the run's body, ``None`` where the scene cannot be loaded."""
    try:
        scene = scenes.scene(episode.scene_id)
        navmap = scenes.navigable_map(scene, np.asarray(episode.start_position, dtype=float), radius, height,
                                      caster=Renderer(scene).caster)
    except (EvaltoolError, OSError):
        return None
    return TopDownMap(navmap.grid, tuple(navmap.frame.origin), navmap.frame.resolution)


def _caption(row: dict | None, manifest: dict) -> tuple[str, str]:
    values = []
    if row is not None:
        for name, fmt in (("sr", "SR {:.0f}"), ("spl", "SPL {:.2f}"), ("ne", "NE {:.2f} m"), ("ndtw", "nDTW {:.2f}")):
            value = row.get(name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                values.append(fmt.format(100 * value if name == "sr" else value))
        if row.get("reason"):
            values.append(f"ended: {row['reason']}")
    stand_ins = manifest.get("stand_ins") or []
    caption = "stand-ins: " + "; ".join(map(str, stand_ins)) if stand_ins else ""
    return ", ".join(values), caption


def plot_run(run_dir: str | Path, out: str | Path | None = None, *, episodes: Sequence[str] | None = None,
             limit: int | None = None) -> list[Path]:
    """Write ``<out>/<episode id>.png`` (default ``out``: ``RUN_DIR/plots``) for the chosen episodes (default:
    every episode the run has a trajectory of, up to ``limit``); returns the files written. A PNG already
    there that ``evaltool plot`` did not write is never replaced."""
    root = Path(run_dir)
    manifest = require_manifest(root)
    if not (root / TRAJECTORIES).is_file():
        raise DataError(f"no {TRAJECTORIES}: the run has no finished episode to plot", path=root)
    trajectories = {t.episode_id: t for t in read_trajectories(root)}
    rows = {str(r["episode_id"]): r for r in read_per_episode(root)}
    chosen = list(trajectories) if episodes is None else [str(e) for e in episodes]
    unknown = [e for e in chosen if e not in trajectories]
    if unknown:
        raise ConfigError(f"--episodes: the run has no trajectory of episode {unknown[0]!r} "
                          f"({len(trajectories)} episodes, e.g. {', '.join(list(trajectories)[:3])})", path=root)
    if limit is not None:
        chosen = chosen[:limit]
    for eid in chosen:
        check_plain_name(eid, key="episode_id", path=root / TRAJECTORIES)
    target = root / "plots" if out is None else Path(out)
    check_output_dir(target, inputs=[root / n for n in (TRAJECTORIES, "per_episode.jsonl", "manifest.json")], what="--out")
    foreign = [target / f"{e}.png" for e in chosen if (target / f"{e}.png").exists() and not is_episode_picture(target / f"{e}.png")]
    if foreign:
        raise ConfigError(f"{foreign[0].name} is there already and evaltool plot did not write it: choose another --out",
                          path=target)
    cfg = _run_config(root, manifest)
    _build, all_eps, _selected, scenes_root = load_split(cfg)
    by_id = {e.episode_id: e for e in all_eps}
    preset = manifest.get("preset") or {}
    radius, height = float(preset.get("agent_radius", 0.1)), float(preset.get("agent_height", 1.5))
    scenes = SceneCache(scenes_root)
    success_distance = float(cfg.success_distance)
    target.mkdir(parents=True, exist_ok=True)
    written = []
    for eid in chosen:
        episode = by_id.get(eid)
        if episode is None:
            raise DataError(f"episode {eid!r} is not in {cfg.benchmark}/{cfg.split}: the run's benchmark changed?", path=root)
        values, caption = _caption(rows.get(eid), manifest)
        top = _top_down(scenes, episode, radius, height)
        if top is None:
            caption = ("no navigable map (the scene could not be loaded); " + caption).strip("; ")
        reference = episode.gt_locations if episode.gt_locations is not None else episode.reference_path
        picture = EpisodePicture(
            episode_id=eid, predicted=trajectories[eid].positions, reference=np.asarray(reference, dtype=float),
            start=np.asarray(episode.start_position, dtype=float),
            start_heading=quaternion_to_heading(episode.start_rotation), goal=episode.goal_positions[0],
            success_distance=success_distance,
            title=f"{cfg.benchmark}/{cfg.split} episode {eid} ({episode.scan})" + (f"\n{values}" if values else ""),
            caption=caption, map=top)
        written.append(draw_episode(picture, target / f"{eid}.png"))
    return written
