"""Repair: make a bag whose recorder died readable by every tool again.

``repair_bag`` rewrites each .mcap without a footer from its complete
chunks (with summary, indexes and footer) and (re)writes metadata.yaml from
what the files hold.
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import CompressionType

from meteorot_ros.bags.conventions import DEFAULT_CHUNK_SIZE, METADATA_FILE, METADATA_RECORD
from meteorot_ros.bags.errors import BagError
from meteorot_ros.bags.mcap_file import McapFile
from meteorot_ros.bags.metadata import (dump_yaml, metadata_dict, read_metadata,
                                        write_metadata_file)
from meteorot_ros.bags.qos import qos_list_lenient
from meteorot_ros.bags.reader import bag_info
from meteorot_ros.bags.records import BagInfo, TopicInfo
from meteorot_ros.bags.scan import FileSummary, fast_summary, schema_name, summarise

__all__ = ["repair_bag"]


def _rewrite(file: Path, chunk_size: int) -> tuple[FileSummary, Path, McapFile]:
    """Copy the readable records of ``file`` into a new complete MCAP file."""
    tmp = file.with_name(file.name + ".repairing")
    if tmp.exists():
        tmp.unlink()
    try:
        out = McapFile(tmp, chunk_size, CompressionType.ZSTD)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _no_room(exc, file, tmp) from None
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schemas: dict[int, Schema] = {}

    def keep(record) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
            schema_map[record.id] = out.schema(record.name, record.data.decode("utf-8"))
        elif isinstance(record, Channel):
            meta = record.metadata
            channel_map[record.id] = out.channel(
                record.topic, schema_map.get(record.schema_id, 0),
                meta.get("offered_qos_profiles", ""), meta.get("topic_type_hash", ""))
        elif isinstance(record, Message):
            if record.channel_id in channel_map:
                out.message(channel_map[record.channel_id], record.data, record.log_time,
                            record.publish_time, record.sequence)
        elif isinstance(record, Metadata) and record.name != METADATA_RECORD:
            out.metadata(record.name, dict(record.metadata))

    try:
        summary = summarise(file, keep)
    except BaseException as exc:
        out.abandon()
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, BagError):
            raise _no_room(exc, file, tmp) from None
        raise
    return summary, tmp, out


def _no_room(exc: OSError, file: Path, tmp: Path) -> OSError:
    """One line for a repair that could not write its copy (a full disk)."""
    return OSError(exc.errno, f"cannot repair {file}: writing {tmp.name} failed: "
                              f"{exc.strerror or exc}; {file.name} is left as it was "
                              f"(the repair needs room for a copy of its readable part)")


def repair_bag(path: str | os.PathLike, *, keep_original: bool = True,
               chunk_size: int = DEFAULT_CHUNK_SIZE) -> BagInfo:
    """Make a bag whose recorder died readable by every tool again.

    Each .mcap without a footer is rewritten from its complete chunks (with
    summary, indexes and footer; the original is kept as ``<name>.broken``
    unless keep_original=False), and metadata.yaml is (re)written from what
    the files hold.  ``path``: the bag folder, or one .mcap (metadata.yaml
    then goes beside it and lists that file only).  Returns the repaired
    bag's BagInfo (``lost_bytes`` tells how much of the old files was lost).
    """
    path = Path(path)
    if path.is_file():
        folder, files = path.parent, (path,)
    elif path.is_dir():
        folder = path
        files = tuple(sorted(p for p in path.glob("*.mcap") if p.is_file()))
        if not files:
            raise BagError(f"bag folder {str(path)!r} holds no .mcap file to repair")
    else:
        raise BagError(f"bag {str(path)!r} does not exist")

    entries: list[tuple[str, int, int, int]] = []
    topics: dict[str, tuple[TopicInfo, list]] = {}
    lost = 0
    for file in files:
        summary = fast_summary(file)
        if summary is None:
            summary, tmp, out = _rewrite(file, chunk_size)
            lost += summary.lost_bytes
            own: dict[str, tuple[TopicInfo, list]] = {}
            _collect(summary, own)
            try:
                out.finish(dump_yaml(metadata_dict(
                    [(file.name, summary.start, summary.end, summary.count)],
                    list(own.values()), None)).strip())
            except OSError as exc:
                tmp.unlink(missing_ok=True)
                raise _no_room(exc, file, tmp) from None
            _collect(summary, topics)
            if keep_original:
                broken = file.with_name(file.name + ".broken")
                os.replace(file, broken)
            os.replace(tmp, file)
        else:
            _collect(summary, topics)
        entries.append((file.name, summary.start, summary.end, summary.count))

    custom = None
    if (folder / METADATA_FILE).is_file():
        try:
            custom = read_metadata(folder).get("custom_data") or None
        except BagError:
            custom = None
    write_metadata_file(folder, metadata_dict(entries, list(topics.values()), custom))
    info = bag_info(folder if path.is_dir() else path, allow_incomplete=True)
    return BagInfo(path=info.path, files=info.files, topics=info.topics,
                   message_count=info.message_count, start_time_ns=info.start_time_ns,
                   end_time_ns=info.end_time_ns, complete=info.complete, lost_bytes=lost)


def _collect(summary: FileSummary, topics: dict[str, tuple[TopicInfo, list]]) -> None:
    for cid, chan in sorted(summary.channels.items()):
        n = summary.counts.get(cid, 0)
        qos_text = chan.metadata.get("offered_qos_profiles", "")
        old = topics.get(chan.topic)
        info = TopicInfo(name=chan.topic, msgtype=schema_name(summary.schemas, chan),
                         message_count=n + (old[0].message_count if old else 0),
                         offered_qos_profiles=qos_text,
                         type_hash=chan.metadata.get("topic_type_hash", ""))
        topics[chan.topic] = (info, qos_list_lenient(qos_text))
