"""Regenerates docs/images/bev-<view>.png: one BEV per view from a generated apartment mid-episode.

    .venv/bin/python docs/examples/bev_examples.py

The agent looks around, walks A* to two frontiers (the farthest first), looks around again; the map,
candidates and trajectory are what the SparseNav loop would have at that decision. The landmark labels
are the scene's objects inside the explored area, drawn where M_S would put them (an illustration:
here they come from the scene, not from perception).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from evaltool.agent.sparsenav import SparseNavConfig, SparseNavPolicy  # noqa: E402
from evaltool.data.actions import Action  # noqa: E402
from evaltool.data.pose import habitat_to_plane  # noqa: E402
from evaltool.geometry.candidates import CandidateIds, generate_candidates  # noqa: E402
from evaltool.geometry.follower import PathFollower  # noqa: E402
from evaltool.geometry.obstacle_map import ObstacleMap  # noqa: E402
from evaltool.geometry.render import MapLabel, RenderConfig, render_bev  # noqa: E402
from evaltool.sim.env import SimEnv  # noqa: E402
from evaltool.sim.presets import get_preset  # noqa: E402
from tests.runs.bench import build_tiny, load_tiny  # noqa: E402


def main(out_dir: Path = ROOT / "docs" / "images") -> list[Path]:
    from evaltool.scenes.resolve import open_scene

    with tempfile.TemporaryDirectory() as tmp:
        _, root, build = build_tiny(Path(tmp))
        episode = load_tiny(build)[0]
        scene = open_scene(episode.scene_id, root)
        preset = get_preset("r2r")
        env = SimEnv(scene, episode, preset, render_rgb=False)
        policy = SparseNavPolicy(SparseNavConfig())
        omap = ObstacleMap(policy.map_config(preset))
        ids = CandidateIds(policy.config.candidates.id_match_radius)
        omap.update(env.reset())

        def look():
            for _ in range(24):
                omap.update(env.step(Action.LEFT))

        look()
        for pick in (-1, 0):
            cands = [c for c in generate_candidates(omap, env.plane_position, env.heading, ids=ids) if c.kind.value == "frontier"]
            target = cands[pick]
            omap.mark_visited(target.plane)
            fol = PathFollower()
            fol.start(omap, env.plane_position, target.plane)
            for _ in range(80):
                st = fol.step(omap, env.plane_position, env.heading)
                if st.action is None:
                    break
                omap.update(env.step(st.action))
            look()
        cands = generate_candidates(omap, env.plane_position, env.heading, ids=ids)
        labels = []
        for obj in scene.objects.values():
            cell = omap.frame.to_cell(habitat_to_plane(np.asarray(obj.center)))
            if omap.frame.contains(cell) and omap.explored[cell[0], cell[1]]:
                labels.append(MapLabel(obj.category, np.asarray(obj.center, dtype=float)))
        out = []
        for view in ("agent_heading_up", "agent_north_up", "global_north_up"):
            r = render_bev(omap, env.plane_position, env.heading, cands, labels[:8], RenderConfig(view=view))
            out.append(r.save_png(out_dir / f"bev-{view}.png"))
        return out


if __name__ == "__main__":
    for p in main():
        print(p)
