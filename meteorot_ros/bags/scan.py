"""Reading one MCAP file, complete or cut short.

``Scan`` walks a file's data section record by record and stops quietly at
the first incomplete or unreadable record (a recorder killed mid-chunk);
``summarise`` builds a ``FileSummary`` (schemas, channels, per-channel
counts and times) from such a walk, ``fast_summary`` from the summary
section of a complete file.  Used by the reader and by repair.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from meteorot_ros.bags.conventions import MAX_TIME_NS, MCAP_MAGIC, PROFILE
from meteorot_ros.bags.errors import BagError

__all__ = ["FileSummary", "Scan", "check_profile", "fast_summary", "schema_name",
           "summarise"]


class Scan:
    """Sequential, truncation-tolerant walk over an MCAP file's data section.

    Yields (schema|channel|message|metadata) records of every complete
    top-level record; stops quietly at the first incomplete or unreadable
    one (a recorder killed mid-chunk), at the footer, or at end of file.
    """

    def __init__(self, path: Path):
        self.path = path
        self.complete = False        # footer (and closing magic) seen
        self.good_bytes = 0          # offset after the last complete record
        self.size = 0
        self.header: Header | None = None
        self.error: str | None = None  # why the walk stopped short of the footer
        self.in_summary = False      # the walk had passed the data section

    def records(self) -> Iterator[Schema | Channel | Message | Metadata]:
        try:
            handle = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"cannot open {self.path}: {exc.strerror or exc}") from None
        with handle:
            self.size = os.fstat(handle.fileno()).st_size
            magic = handle.read(8)
            if magic != MCAP_MAGIC:
                if len(magic) < 8 and MCAP_MAGIC.startswith(magic):
                    self.error = "file ends inside the MCAP magic"
                    return
                raise BagError(f"{self.path} is not an MCAP file (bad magic {magic!r})")
            self.good_bytes = 8
            in_data = True
            while True:
                head = handle.read(9)
                if len(head) < 9:
                    if head:
                        self.error = "file ends inside a record header"
                    else:
                        self.error = "file ends without a footer"
                    return
                opcode, length = struct.unpack("<BQ", head)
                if length > self.size:
                    self.error = f"record of {length} bytes runs past the end of the file"
                    return
                body = handle.read(length)
                if len(body) < length:
                    self.error = "file ends inside a record"
                    return
                try:
                    records = self._decode(opcode, body)
                except Exception as exc:  # corrupt record: treat like the end
                    self.error = f"unreadable record (opcode {opcode:#x}): {exc}"
                    return
                self.good_bytes += 9 + length
                if opcode == Opcode.FOOTER:
                    self.complete = handle.read(8) == MCAP_MAGIC
                    return
                if opcode == Opcode.DATA_END:
                    in_data = False        # the summary repeats schemas/channels
                    self.in_summary = True
                if in_data:
                    yield from records

    def _decode(self, opcode: int, body: bytes) -> list:
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.HEADER:
            self.header = Header.read(stream)
            return []
        if opcode == Opcode.SCHEMA:
            return [Schema.read(stream)]
        if opcode == Opcode.CHANNEL:
            return [Channel.read(stream)]
        if opcode == Opcode.MESSAGE:
            return [Message.read(stream, len(body))]
        if opcode == Opcode.METADATA:
            return [Metadata.read(stream)]
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            return [r for r in breakup_chunk(chunk, validate_crc=True)
                    if isinstance(r, (Schema, Channel, Message))]
        return []


def schema_name(schemas: dict[int, Schema], channel: Channel) -> str:
    schema = schemas.get(channel.schema_id)
    return schema.name if schema is not None else ""


def check_profile(scan: Scan) -> None:
    if scan.header is not None and scan.header.profile != PROFILE:
        raise BagError(f"{scan.path} has MCAP profile {scan.header.profile!r}, not "
                       f"{PROFILE!r}: not a rosbag2 file")


@dataclass
class FileSummary:
    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start: int = MAX_TIME_NS
    end: int = 0
    count: int = 0
    complete: bool = False
    lost_bytes: int = 0
    error: str | None = None         # why a scan stopped short of the footer
    in_summary: bool = False         # ... after the data section had ended
    good_bytes: int = 0              # offset after the last complete record


def summarise(file: Path, keep=None) -> FileSummary:
    """Scan a file: schemas, channels, per-channel counts and times.
    ``keep(record)`` is called for every record (used by repair_bag)."""
    summary = FileSummary(file)
    scan = Scan(file)
    for record in scan.records():
        if keep is not None:
            keep(record)
        if isinstance(record, Message):
            summary.count += 1
            summary.counts[record.channel_id] = summary.counts.get(record.channel_id, 0) + 1
            summary.start = min(summary.start, record.log_time)
            summary.end = max(summary.end, record.log_time)
        elif isinstance(record, Schema):
            summary.schemas[record.id] = record
        elif isinstance(record, Channel):
            summary.channels[record.id] = record
    check_profile(scan)
    summary.complete = scan.complete
    summary.error, summary.in_summary = scan.error, scan.in_summary
    summary.good_bytes = scan.good_bytes
    summary.lost_bytes = max(0, scan.size - scan.good_bytes) if not scan.complete else 0
    return summary


def fast_summary(file: Path) -> FileSummary | None:
    """From the summary section of a complete file (no decompression)."""
    from mcap.reader import make_reader
    try:
        with open(file, "rb") as handle:
            reader = make_reader(handle)
            header = reader.get_header()
            summary = reader.get_summary()
    except Exception:
        return None
    if summary is None or summary.statistics is None or header.profile != PROFILE:
        return None
    stats = summary.statistics
    out = FileSummary(file, schemas=dict(summary.schemas), channels=dict(summary.channels),
                       counts=dict(stats.channel_message_counts), count=stats.message_count,
                       complete=True)
    if stats.message_count:
        out.start, out.end = stats.message_start_time, stats.message_end_time
    return out
