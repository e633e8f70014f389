"""Scoring from logs: every episode log of a run folder -> episodes and trajectories.

Reads only the ``/episode``, ``/agent/step`` and ``/agent/decision`` channels: no image chunk is
decompressed (see ``EpisodeLogReader.chunk_plan``).
"""

from __future__ import annotations

from pathlib import Path

from evaltool.data.episode import Episode
from evaltool.data.trajectory import Trajectory
from evaltool.errors import LogError


def _run_folder_logs(root: Path, notes: list[str]) -> list[Path] | None:
    """The logs a run folder's manifest lists whose episode finished (has a row); ``None`` when
    ``root`` (or its parent, for ``RUN/episodes``) is not a run folder with a file list."""
    from evaltool.runs.folder import PER_EPISODE, _read_jsonl, listed_files

    for folder in (root, root.parent):
        listed = listed_files(folder) if (folder / "manifest.json").is_file() else None
        if listed is None:
            continue
        finished = {str(r["episode_id"]) for r in _read_jsonl(folder / PER_EPISODE)}
        logs = [folder / f for f in listed if f.endswith(".mcap")]
        unfinished = [p for p in logs if p.stem not in finished]
        if unfinished:
            notes.append(f"{len(unfinished)} episode log(s) of unfinished episodes not scored: "
                         f"{', '.join(p.stem for p in unfinished[:5])}")
        stray = sorted(set(folder.rglob("*.mcap")) - set(logs))
        if stray:
            notes.append(f"{len(stray)} *.mcap file(s) not listed in the run's manifest ignored (e.g. {stray[0].name})")
        return sorted(p for p in logs if p.stem in finished and p.is_file())
    return None


def load_run_dir(path: str | Path, recover: bool = False, notes: list[str] | None = None
                 ) -> tuple[list[Episode], dict[str, Trajectory]]:
    """Episodes (with goals and gt locations where logged) and their trajectories, by episode id.

    In a run folder whose manifest lists its files, only the listed logs of finished episodes are
    read (an unfinished episode's log and logs of earlier runs are skipped, with a line in ``notes``);
    elsewhere every ``*.mcap`` below ``path``."""
    from evaltool.logs.reader import EpisodeLogReader

    root = Path(path)
    if not root.is_dir():
        raise LogError("not a run folder", path=root)
    notes = notes if notes is not None else []
    listed = _run_folder_logs(root, notes)
    files = listed if listed is not None else sorted(root.rglob("*.mcap"))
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
