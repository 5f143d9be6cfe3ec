"""One rosbag2-profile MCAP file being written, straight to the OS.

``McapFile`` wraps mcap's Writer (chunked, indexed, with statistics and
CRCs) over an unbuffered file, so every finished chunk reaches the
operating system at once; a recorder killed with SIGKILL loses at most the
chunk in progress.  Shared by ``BagWriter`` and ``repair_bag``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

from mcap.writer import CompressionType, IndexType, Writer

from meteorot_ros.bags.conventions import (MAX_TIME_NS, METADATA_KEY, METADATA_RECORD,
                                           PROFILE, SCHEMA_ENCODING, SERIALIZATION_FORMAT)
from meteorot_ros.bags.metadata import FileEntry

__all__ = ["COMPRESSION", "McapFile"]

# The MCAP header's library field.  It names the module the writer lived in
# before the bags package was split; kept so that bags stay byte-identical.
LIBRARY = "meteorot_ros bag.py (mcap-python)"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE, "": CompressionType.NONE}


class _UnbufferedFile:
    """Write-through file for mcap's Writer: every write reaches the OS.

    Deliberately not an io.RawIOBase (mcap would wrap that in a buffer)."""

    def __init__(self, path: Path, fsync: bool = False):
        self._raw = io.FileIO(path, "xb")
        self._position = 0
        self._fsync = fsync

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:
            written = self._raw.write(view)
            if written is None:          # pragma: no cover - non-blocking only
                continue
            view = view[written:]
        self._position += total
        return total

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()


class McapFile:
    """One rosbag2-profile MCAP file being written (shared by BagWriter and
    repair_bag)."""

    def __init__(self, path: Path, chunk_size: int, compression: CompressionType,
                 fsync: bool = False):
        self.path = path
        self._out = _UnbufferedFile(path, fsync=fsync)
        try:
            self._writer = Writer(self._out, chunk_size=chunk_size, compression=compression,
                                  index_types=IndexType.ALL, use_chunking=True,
                                  use_statistics=True, use_summary_offsets=True,
                                  enable_crcs=True)
            self._writer.start(profile=PROFILE, library=LIBRARY)
        except BaseException:
            self._out.close()           # e.g. ENOSPC on the magic: no open file left
            raise
        self._schemas: dict[str, int] = {}
        self.start_ns = MAX_TIME_NS
        self.end_ns = 0
        self.count = 0

    def schema(self, msgtype: str, definition: str) -> int:
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding=SCHEMA_ENCODING, data=definition.encode("utf-8"))
        return self._schemas[msgtype]

    def channel(self, topic: str, schema_id: int, qos_yaml: str, type_hash: str) -> int:
        return self._writer.register_channel(
            topic=topic, message_encoding=SERIALIZATION_FORMAT, schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash})

    def message(self, channel_id: int, data: bytes, log_time: int, publish_time: int,
                sequence: int) -> None:
        self._writer.add_message(channel_id=channel_id, log_time=log_time, data=data,
                                 publish_time=publish_time, sequence=sequence)
        self.count += 1
        self.start_ns = min(self.start_ns, log_time)
        self.end_ns = max(self.end_ns, log_time)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        flush = getattr(self._writer, "flush", None)    # mcap >= 1.2
        if flush is not None:
            flush()

    def finish(self, serialized_metadata: str | None) -> None:
        try:
            if serialized_metadata is not None:
                self._writer.add_metadata(METADATA_RECORD, {METADATA_KEY: serialized_metadata})
            self._writer.finish()
            self._out.flush()
        finally:
            self._out.close()

    def abandon(self) -> None:
        self._out.close()

    def file_entry(self, relative: str) -> FileEntry:
        return (relative, self.start_ns, self.end_ns, self.count)
