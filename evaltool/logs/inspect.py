"""``evaltool inspect``: topics (or channels), message types, counts and duration of any log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from evaltool.errors import LogError
from evaltool.io.files import why_missing
from evaltool.logs.bags import TopicInfo, bag_kind, bag_topics, open_bag
from evaltool.logs.reader import EpisodeLogReader


@dataclass(frozen=True)
class LogInfo:
    path: Path
    kind: str
    start_ns: int
    end_ns: int
    topics: tuple[TopicInfo, ...]
    damage: str | None = None

    @property
    def duration_s(self) -> float:
        return max(self.end_ns - self.start_ns, 0) / 1e9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)


def _inspect_mcap(path: Path, recover: bool) -> LogInfo:
    with EpisodeLogReader(path, recover=recover) as r:
        damage = r.verify()  # every chunk decompressed and checked: an intact summary is not an intact log
        if damage is not None and r.damage is None:
            raise LogError(f"{damage}; `evaltool inspect --recover` lists the messages before the damage", path=path)
        topics = tuple(sorted((TopicInfo(t, s, n) for t, (s, n) in r.topics().items()), key=lambda t: t.topic))
        start, end = r.time_range()
        if r.damage is not None:
            return LogInfo(path, "mcap (recovered)", start, end, topics, r.damage)
        return LogInfo(path, f"mcap (profile {r.profile() or 'none'})", start, end, topics)


def inspect_log(path: str | Path, recover: bool = False) -> LogInfo:
    """Summary of a ROS1 .bag, a ROS2 bag folder, a ROS2 .mcap or an episode log."""
    p = Path(path)
    if not p.exists():
        raise LogError(why_missing(p), path=p)
    kind = bag_kind(p)
    if kind == "mcap":
        return _inspect_mcap(p, recover)
    with open_bag(p) as r:
        storage = ""
        if p.is_dir():
            suffixes = {f.suffix for f in p.iterdir()}
            storage = " (sqlite3)" if ".db3" in suffixes else " (mcap)" if ".mcap" in suffixes else ""
        start = int(r.start_time) if r.message_count else 0
        end = int(r.end_time) if r.message_count else 0
        return LogInfo(p, kind + storage, start, end, tuple(bag_topics(r)))


def format_info(info: LogInfo) -> str:
    lines = [
        f"{info.path}: {info.kind}",
        f"  duration {info.duration_s:.3f} s, {info.message_count} messages, start {info.start_ns} ns",
    ]
    if info.damage:
        lines.append(f"  damaged: {info.damage}")
    w_t = max([len(t.topic) for t in info.topics] + [5])
    w_m = max([len(t.msgtype) for t in info.topics] + [4])
    lines.append(f"  {'topic':<{w_t}}  {'type':<{w_m}}  count")
    lines += [f"  {t.topic:<{w_t}}  {t.msgtype:<{w_m}}  {t.count}" for t in info.topics]
    return "\n".join(lines)
