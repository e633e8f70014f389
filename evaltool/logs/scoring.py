"""Scoring from logs: every episode log of a run folder -> episodes and trajectories.

Reads only the ``/episode``, ``/agent/step`` and ``/agent/decision`` channels: no image chunk is
decompressed (see ``EpisodeLogReader.chunk_plan``). :func:`load_perception` reads the perception
channels (``/perception/trigger``, ``/perception/segmentation``) for the perception metrics.
"""

from __future__ import annotations

from pathlib import Path

from evaltool.data.episode import Episode
from evaltool.data.trajectory import Trajectory
from evaltool.errors import LogError
from evaltool.io.run_files import PER_EPISODE, listed_files, read_jsonl
from evaltool.logs import schemas as S
from evaltool.logs.reader import EpisodeLogReader
from evaltool.metrics.perception import (
    GoldLandmark,
    PerceptionEpisode,
    call_passes,
    key_sets,
    recorded,
    summarize,
)


def _run_folder_logs(root: Path, notes: list[str]) -> list[Path] | None:
    """The logs a run folder's manifest lists whose episode finished (has a row); ``None`` when
    ``root`` (or its parent, for ``RUN/episodes``) is not a run folder with a file list."""
    for folder in (root, root.parent):
        listed = listed_files(folder) if (folder / "manifest.json").is_file() else None
        if listed is None:
            continue
        status = {str(r["episode_id"]): r.get("status") for r in read_jsonl(folder / PER_EPISODE)}
        finished = set(status)
        logs = [folder / f for f in listed if f.endswith(".mcap")]
        unfinished = [p for p in logs if p.stem not in finished]
        if unfinished:
            notes.append(f"{len(unfinished)} episode log(s) of unfinished episodes not scored: "
                         f"{', '.join(p.stem for p in unfinished[:5])}")
        stray = sorted(set(folder.rglob("*.mcap")) - set(logs))
        if stray:
            notes.append(f"{len(stray)} *.mcap file(s) not listed in the run's manifest ignored (e.g. {stray[0].name})")
        missing = [p for p in logs if p.stem in finished and not p.is_file()]
        never = [p for p in missing if status[p.stem] != "ok" and not p.exists()]  # failed before its log opened
        if never:
            notes.append(f"{len(never)} failed episode(s) without a log not scored: {', '.join(p.stem for p in never[:5])}")
        missing = [p for p in missing if p not in never]
        if missing:
            what = "is a folder, not a log" if missing[0].is_dir() else "is missing"
            more = (f" ({len(missing)} listed logs of finished episodes are missing: "
                    f"{', '.join(p.stem for p in missing[:5])}{', ...' if len(missing) > 5 else ''})") if len(missing) > 1 else ""
            raise LogError(f"the log of finished episode {missing[0].stem}, listed in manifest.json, {what}{more}: "
                           "restore it, or score the run's predictions.json (`evaltool score --predictions`)",
                           path=missing[0])
        return sorted(p for p in logs if p.stem in finished and p not in never)
    return None


def load_run_dir(path: str | Path, recover: bool = False, notes: list[str] | None = None
                 ) -> tuple[list[Episode], dict[str, Trajectory]]:
    """Episodes (with goals and gt locations where logged) and their trajectories, by episode id.

    In a run folder whose manifest lists its files, only the listed logs of finished episodes are
    read (an unfinished episode's log and logs of earlier runs are skipped, with a line in ``notes``);
    elsewhere every ``*.mcap`` below ``path``; ``path`` may also be one episode log."""
    root = Path(path)
    if root.is_file() and root.suffix == ".mcap":  # one episode log
        files = [root]
    elif not root.is_dir():
        raise LogError("not a run folder or an episode log (.mcap)", path=root)
    else:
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


def perception_from_log(reader):
    """One log's :class:`~evaltool.metrics.perception.PerceptionEpisode`, or ``None`` when it has no
    trigger records (a run with semantic scope ``none``)."""
    import numpy as np


    reader.load([S.TRIGGER.topic, S.SEGMENTATION.topic, S.TRUTH_OBJECTS.topic])
    triggers = [m for _, m in reader.messages(S.TRIGGER.topic)]
    if not triggers:
        return None
    ep = reader.episode()
    for i, m in enumerate(triggers):
        if "fired" not in m or "relevant" not in m:
            raise LogError(f"/perception/trigger message {i} lacks 'fired' or 'relevant' (a log older than "
                           "the perception metrics?)", path=reader.path)
        for key in ("relevant", "relevant_unlocalized", "prompted"):
            v = m.get(key)
            if v is not None and (not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)):
                raise LogError(f"/perception/trigger message {i}: {key} = {v!r}: expected a list of object ids or null",
                               path=reader.path)
    segs = [m for _, m in reader.messages(S.SEGMENTATION.topic)]
    last: dict[int, tuple[str, np.ndarray]] = {}
    for m in segs:
        for e in m.get("entries") or ():
            last[int(e["id"])] = (str(e["label"]), np.asarray(e["center"], dtype=float))
    relevant = key_sets([m["relevant"] for m in triggers])
    unloc, prompted = recorded(triggers, "relevant_unlocalized"), recorded(triggers, "prompted")
    # real scans have no landmark ids: the gold landmarks are the objects seen while relevant (their
    # categories and centres are on /truth/objects where the log recorded the truth)
    ids = {str(x) for s in ep.sub_instructions for x in s.landmark_ids}
    gold = tuple(GoldLandmark(str(lm.object_id), lm.category, np.asarray(lm.center, float))
                 for lm in ep.landmarks if str(lm.object_id) in ids)
    relevance = "landmark ids"
    if not ids and relevant is not None:
        relevance = "category"
        objects = _truth_objects(reader)
        seen = sorted({k for r in relevant for k in r}, key=int)
        gold = tuple(GoldLandmark(k, objects[k][0], objects[k][1]) for k in seen if k in objects)
    queried = frozenset(lab for m in triggers for lab in m.get("active") or ())
    labels = [len(m.get("query") or ()) for m in segs]
    passes = [call_passes(n) for n in labels]
    return PerceptionEpisode(ep.episode_id, np.array([bool(m["fired"]) for m in triggers], dtype=bool), relevant,
                             prompted, unloc, len(segs), int(sum(int(m["pixels"]) for m in segs)),
                             float(sum(float(m["seconds"]) for m in segs)), sum(labels), sum(p[0] for p in passes),
                             sum(p[1] for p in passes), tuple(last[k] for k in sorted(last)), gold, queried, relevance)


def _truth_objects(reader) -> dict:
    """Object key -> (category, centre) from the log's ``/truth/objects`` (empty without one)."""
    import numpy as np


    out = {}
    for _, m in reader.messages(S.TRUTH_OBJECTS.topic):
        for o in m.get("objects") or ():
            out[str(o["id"])] = (str(o["category"]), np.asarray(o["center"], dtype=float))
    return out


def load_perception(path: str | Path, recover: bool = False) -> list:
    """The perception records of every episode log of a run folder (logs without any are left out)."""
    out = []
    for f in [Path(path)] if Path(path).is_file() else sorted(Path(path).rglob("*.mcap")):
        with EpisodeLogReader(f, recover=recover) as r:
            p = perception_from_log(r)
            if p is not None:
                out.append(p)
    return out


def perception_summary(path: str | Path, *, n_boot: int = 1000, seed: int = 0) -> dict | None:
    """The pooled perception metrics of a run folder's logs (``None`` when no log has trigger records)."""
    eps = load_perception(path)
    return summarize(eps, n_boot=n_boot, seed=seed) if eps else None
