"""Open ROS1 ``.bag`` files, ROS2 bag folders (sqlite3 / MCAP storage) and bare ROS2 ``.mcap`` files.

Everything goes through rosbags' AnyReader with an explicit typestore: ROS1 Noetic for ``.bag``, ROS2
Humble otherwise (bags carry their own message definitions; the store fills in what a file lacks).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from evaltool.errors import LogError
from evaltool.io.files import why_missing


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    msgtype: str
    count: int


def bag_kind(path: Path) -> str:
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise LogError("a folder without metadata.yaml is not a ROS2 bag", path=path)
        return "ros2 bag"
    if path.suffix == ".bag":
        return "ros1 bag"
    if path.suffix == ".mcap":
        return "mcap"
    raise LogError("unknown log type (expected .bag, .mcap or a ROS2 bag folder)", path=path)


def _errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as R1Error
    from rosbags.rosbag2 import ReaderError as R2Error

    return (AnyReaderError, R1Error, R2Error, OSError, ValueError, KeyError, EOFError)


@contextmanager
def open_bag(path: str | Path) -> Iterator[Any]:
    """An open rosbags AnyReader over ``path``; damage becomes a LogError naming the file."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise LogError(why_missing(p, "no such bag or log"), path=p)
    kind = bag_kind(p)
    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1 bag" else Stores.ROS2_HUMBLE)
    try:
        reader = AnyReader([p], default_typestore=store)
        reader.open()
    except _errors() as exc:
        raise LogError(f"cannot open {kind}: {exc}", path=p) from None
    try:
        yield reader
    finally:
        reader.close()


def bag_topics(reader: Any) -> list[TopicInfo]:
    return sorted((TopicInfo(name, info.msgtype or "", int(info.msgcount)) for name, info in reader.topics.items()), key=lambda t: t.topic)


def connections_for(reader: Any, topic: str, *, path: str | Path, types: tuple[str, ...] = ()) -> list[Any]:
    """Connections of ``topic``; a missing topic or an unexpected type is a LogError listing what exists."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ", ".join(f"{t.topic} ({t.msgtype})" for t in bag_topics(reader))
        raise LogError(f"topic {topic} not in the bag; topics: {have}", path=path)
    if types:
        bad = [c.msgtype for c in conns if c.msgtype not in types]
        if bad:
            raise LogError(f"topic {topic}: unsupported message type {bad[0]} (expected {' or '.join(types)})", path=path)
    return conns


def iter_decoded(reader: Any, conns: list[Any], *, path: str | Path) -> Iterator[tuple[Any, int, Any]]:
    """(connection, log time ns, decoded message); a bad message is a LogError naming topic and time."""
    last = None
    try:
        for conn, t, raw in reader.messages(connections=conns):
            last = (conn.topic, t)
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except LogError:
        raise
    except Exception as exc:  # rosbags raises many types on damaged data; name where it happened
        where = "before the first message" if last is None else f"after {last[0]} at t={last[1]} ns"
        raise LogError(f"cannot read the bag {where}: {type(exc).__name__}: {exc}", path=path) from None


def stamp_ns(msg: Any) -> int:
    """``header.stamp`` of a message in nanoseconds."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)
