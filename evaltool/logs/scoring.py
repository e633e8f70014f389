"""Scoring from logs: every episode log of a run folder -> episodes and trajectories.

Reads only the ``/episode``, ``/agent/step`` and ``/agent/decision`` channels: no image chunk is
decompressed (see ``EpisodeLogReader.chunk_plan``).
"""

from __future__ import annotations

from pathlib import Path

from evaltool.data.episode import Episode
from evaltool.data.trajectory import Trajectory
from evaltool.errors import LogError


def load_run_dir(path: str | Path, recover: bool = False) -> tuple[list[Episode], dict[str, Trajectory]]:
    """Episodes (with goals and gt locations where logged) and their trajectories, by episode id."""
    from evaltool.logs.reader import EpisodeLogReader

    root = Path(path)
    if not root.is_dir():
        raise LogError("not a run folder", path=root)
    files = sorted(root.rglob("*.mcap"))
    if not files:
        raise LogError("no *.mcap episode logs in the run folder", path=root)
    episodes: list[Episode] = []
    trajectories: dict[str, Trajectory] = {}
    seen: dict[str, Path] = {}
    for f in files:
        with EpisodeLogReader(f, recover=recover) as r:
            ep = r.episode()
            if ep.episode_id in seen:
                raise LogError(f"episode {ep.episode_id} is logged twice (also in {seen[ep.episode_id]})", path=f)
            seen[ep.episode_id] = f
            episodes.append(ep)
            trajectories[ep.episode_id] = r.trajectory(ep.episode_id)
    return episodes, trajectories
