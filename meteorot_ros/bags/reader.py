"""The bag reader: messages and summaries of a bag folder or a bare .mcap.

``read_bag(path)`` yields ``BagMessage`` records in file order (the
recorder's arrival order); ``bag_info(path)`` and ``bag_topics(path)``
summarise a bag; ``mcap_files(path)`` lists its files.

An incomplete bag (a file cut short or without summary and footer, a
missing or inconsistent metadata.yaml; see ``integrity.check_bag``) is
refused: read_bag/bag_info/bag_topics raise ``IncompleteBagError`` (a
BagError) unless ``allow_incomplete=True``, which reads what is there (the
messages of every complete chunk).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from mcap.records import Channel, Message, Schema

from meteorot_ros.bags.conventions import MAX_TIME_NS, METADATA_FILE
from meteorot_ros.bags.errors import BagError
from meteorot_ros.bags.integrity import require_complete
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.records import BagInfo, BagMessage, TopicInfo
from meteorot_ros.bags.scan import Scan, check_profile, fast_summary, schema_name, summarise

__all__ = ["bag_info", "bag_topics", "mcap_files", "read_bag"]


def mcap_files(path: str | os.PathLike) -> tuple[Path, ...]:
    """The .mcap files of a bag: the file itself, or a folder's files (those
    metadata.yaml lists when it lists existing ones, else every *.mcap)."""
    path = Path(path)
    if path.is_file():
        return (path,)
    if not path.is_dir():
        raise BagError(f"bag {str(path)!r} does not exist")
    if (path / METADATA_FILE).is_file():
        try:
            listed = read_metadata(path).get("relative_file_paths") or []
            files = tuple(path / Path(str(p)).name for p in listed)
            if files and all(f.is_file() for f in files):
                return files
        except BagError:
            pass
    files = tuple(sorted(p for p in path.glob("*.mcap") if p.is_file()))
    if not files:
        raise BagError(f"bag folder {str(path)!r} holds no .mcap file")
    return files


def read_bag(path: str | os.PathLike, *, topics: Iterable[str] | None = None,
             allow_incomplete: bool = False) -> Iterator[BagMessage]:
    """Every message of a bag folder or .mcap file, in file order.

    Raises IncompleteBagError (at once, not on iteration) for an incomplete
    bag unless ``allow_incomplete``: then it reads the files there up to
    their last complete chunk.  ``topics`` limits it to those topics: an
    absolute name (``/a/meteorot/odometry``) is that topic, a relative one
    (``meteorot/odometry``) that name in any namespace, as ROS resolves it
    (``/meteorot/odometry``, ``/a/meteorot/odometry``, ...)."""
    integrity = require_complete(path, allow_incomplete)
    wanted = None if topics is None else TopicFilter(topics)
    return _messages(integrity.files, wanted)


class TopicFilter:
    """Membership of recorded (absolute) topic names in a list of names,
    relative ones matching in any namespace (see `read_bag`)."""

    def __init__(self, names: Iterable[str]):
        names = list(names)
        self.absolute = {n for n in names if n.startswith("/")}
        self.relative = tuple("/" + n.strip("/") for n in names if not n.startswith("/"))

    def __contains__(self, topic: str) -> bool:
        return topic in self.absolute or bool(self.relative and topic.endswith(self.relative))


def _messages(files: tuple[Path, ...], wanted) -> Iterator[BagMessage]:
    for file in files:
        scan = Scan(file)
        schemas: dict[int, Schema] = {}
        channels: dict[int, tuple[str, str]] = {}
        for record in scan.records():
            if isinstance(record, Message):
                chan = channels.get(record.channel_id)
                if chan is None or (wanted is not None and chan[0] not in wanted):
                    continue
                yield BagMessage(topic=chan[0], msgtype=chan[1], data=bytes(record.data),
                                 log_time_ns=record.log_time,
                                 publish_time_ns=record.publish_time,
                                 sequence=record.sequence)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schema_name(schemas, record))
        check_profile(scan)


def bag_info(path: str | os.PathLike, *, allow_incomplete: bool = False) -> BagInfo:
    """Topics, counts, times and state of a bag folder or .mcap file, from
    the files themselves (the summary of complete files, else a scan).

    Raises IncompleteBagError for an incomplete bag unless
    ``allow_incomplete`` (then ``complete`` is False in what it returns)."""
    integrity = require_complete(path, allow_incomplete)
    files = integrity.files
    topics: dict[str, TopicInfo] = {}
    start, end, count, complete, lost = MAX_TIME_NS, 0, 0, integrity.complete, 0
    for file in files:
        summary = integrity.summaries.get(file) or fast_summary(file) or summarise(file)
        complete &= summary.complete
        lost += summary.lost_bytes
        count += summary.count
        if summary.count:
            start, end = min(start, summary.start), max(end, summary.end)
        for cid, chan in sorted(summary.channels.items()):
            n = summary.counts.get(cid, 0)
            old = topics.get(chan.topic)
            topics[chan.topic] = TopicInfo(
                name=chan.topic, msgtype=schema_name(summary.schemas, chan),
                message_count=n + (old.message_count if old else 0),
                offered_qos_profiles=chan.metadata.get("offered_qos_profiles", ""),
                type_hash=chan.metadata.get("topic_type_hash", ""))
    if not count:
        start = end = 0
    return BagInfo(path=Path(path), files=files, topics=topics, message_count=count,
                   start_time_ns=start, end_time_ns=end, complete=complete, lost_bytes=lost)


def bag_topics(path: str | os.PathLike, *, allow_incomplete: bool = False
               ) -> dict[str, tuple[str, int]]:
    """topic -> (msgtype, message count) of a bag folder or .mcap file."""
    info = bag_info(path, allow_incomplete=allow_incomplete)
    return {name: (t.msgtype, t.message_count) for name, t in info.topics.items()}
