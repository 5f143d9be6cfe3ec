"""rosbag2-compatible MCAP bags, written and read as CDR bytes (ROS-free).

Never imports rclpy: messages cross this module as serialized CDR bytes (what
a ``raw=True`` subscription hands over and ``rclpy.serialization`` produces).

A bag is a folder, as rosbag2 (Jazzy) lays it out::

    <folder>/metadata.yaml          rosbag2_bagfile_information, version 9
    <folder>/<folder name>_0.mcap   profile ros2, ros2msg schemas, cdr channels

Writing (``BagWriter``): chunked (zstd) and indexed MCAP.  The file is written
unbuffered, so every finished chunk reaches the operating system at once; a
chunk is finished when it holds ``chunk_size`` bytes or ``flush_interval_s``
seconds after the last one.  A recorder killed with SIGKILL therefore loses
at most the chunk in progress; ``read_bag`` still yields every complete chunk
of such a file, and ``repair_bag`` rewrites it with its summary and footer and
writes the missing metadata.yaml.

``close()`` writes the rosbag2 Metadata record, the summary and footer, then
metadata.yaml (atomically).  It is idempotent, thread-safe and may be called
from a Python signal handler: when the handler interrupted a ``write()`` of
the same thread, the close is deferred to the end of that ``write()``.
``install_signal_close(writer)`` installs such handlers for SIGINT/SIGTERM.

In a ROS node (rclpy owns SIGINT): close the writer in the ``finally`` after
spinning (rclpy turns SIGINT into KeyboardInterrupt/ExternalShutdownException),
and call ``install_signal_close(writer, signals=(signal.SIGTERM,))`` after
``rclpy.init()`` so that SIGTERM also closes the bag before the process ends.

Reading: ``read_bag(path)`` yields ``BagMessage`` records in file order (the
recorder's arrival order) from a bag folder or a bare .mcap, complete or
truncated; ``bag_topics(path)`` and ``bag_info(path)`` summarise a bag.
"""

from __future__ import annotations

import io
import numbers
import os
import re
import signal
import struct
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from meteorot_ros.bags import message_definitions as msgdefs

__all__ = [
    "BAG_VERSION",
    "BagClosedError",
    "BagError",
    "BagInfo",
    "BagMessage",
    "BagWriter",
    "DEFAULT_CHUNK_SIZE",
    "TopicInfo",
    "bag_info",
    "bag_topics",
    "install_signal_close",
    "mcap_files",
    "qos_profile_dict",
    "qos_profiles_yaml",
    "read_bag",
    "read_metadata",
    "repair_bag",
]

BAG_VERSION = 9                    # rosbag2 metadata version (Jazzy)
ROS_DISTRO = "jazzy"
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
PROFILE = "ros2"
METADATA_FILE = "metadata.yaml"
METADATA_RECORD = "rosbag2"
METADATA_KEY = "serialized_metadata"
DEFAULT_CHUNK_SIZE = 512 * 1024    # bytes of uncompressed records per chunk
DEFAULT_FLUSH_INTERVAL_S = 2.0
MAX_TIME_NS = 2**63 - 1            # rosbag2's starting_time of an empty bag
MCAP_MAGIC = b"\x89MCAP0\r\n"
_LIBRARY = "meteorot_ros bag.py (mcap-python)"
_HASH_RE = re.compile(r"^RIHS01_[0-9a-f]{64}$")
_TOPIC_RE = re.compile(r"^/[A-Za-z0-9_~{}/]*$")
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE}


class BagError(ValueError):
    """Bad input to the bag writer/reader, or a file that is not a bag."""


class BagClosedError(RuntimeError):
    """write()/add_topic() on a closed BagWriter."""


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str            # pkg/msg/Type
    data: bytes             # CDR
    log_time_ns: int
    publish_time_ns: int
    sequence: int


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: str = ""     # YAML text (a list of profiles), may be ''
    type_hash: str = ""


@dataclass(frozen=True)
class BagInfo:
    path: Path                          # the folder (or the .mcap given)
    files: tuple[Path, ...]
    topics: dict[str, TopicInfo]
    message_count: int
    start_time_ns: int                  # 0 when empty
    end_time_ns: int                    # 0 when empty
    complete: bool                      # every file has its footer
    lost_bytes: int = 0                 # bytes after the last readable record

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_time_ns - self.start_time_ns)


# ------------------------------------------------------------------ QoS YAML

_QOS_NAMES = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": ("system_default", "automatic", "manual_by_node", "manual_by_topic",
                   "unknown", "best_available"),
}
_QOS_TIMES = ("deadline", "lifespan", "liveliness_lease_duration")
_INFINITE = {"sec": 9223372036, "nsec": 854775807}   # RMW_DURATION_INFINITE


def _policy_name(key: str, value: Any) -> str:
    names = _QOS_NAMES[key]
    if isinstance(value, bool):
        raise BagError(f"QoS {key} must be a policy name or number, not {value!r}")
    if isinstance(value, int):
        if not 0 <= value < len(names):
            raise BagError(f"QoS {key} {value!r} is not one of 0..{len(names) - 1}")
        return names[value]
    name = getattr(value, "name", value)          # an enum (rclpy's) -> its name
    name = str(name).strip().lower()
    if name not in names:
        raise BagError(f"QoS {key} {value!r} is not one of {', '.join(names)}")
    return name


def _qos_time(key: str, value: Any) -> dict:
    if value is None:
        return dict(_INFINITE)
    if isinstance(value, dict):
        try:
            return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
        except (KeyError, TypeError, ValueError):
            raise BagError(f"QoS {key} {value!r} needs integer 'sec' and 'nsec'") from None
    nanoseconds = getattr(value, "nanoseconds", value)   # rclpy Duration or int ns
    if isinstance(nanoseconds, bool) or not isinstance(nanoseconds, int) or nanoseconds < 0:
        raise BagError(f"QoS {key} {value!r} is not a duration")
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def qos_profile_dict(profile: Any) -> dict:
    """One offered QoS profile in rosbag2's version-9 form.

    ``profile`` is a mapping with rosbag2's keys (policy names or numbers) or
    any object with rclpy QoSProfile's attributes (history, depth,
    reliability, durability, deadline, lifespan, liveliness,
    liveliness_lease_duration, avoid_ros_namespace_conventions).
    """
    def get(key, default=None):
        if isinstance(profile, dict):
            return profile.get(key, default)
        return getattr(profile, key, default)

    out: dict[str, Any] = {
        "history": _policy_name("history", get("history", "keep_last")),
        "depth": int(get("depth", 0) or 0),
        "reliability": _policy_name("reliability", get("reliability", "reliable")),
        "durability": _policy_name("durability", get("durability", "volatile")),
    }
    out["deadline"] = _qos_time("deadline", get("deadline"))
    out["lifespan"] = _qos_time("lifespan", get("lifespan"))
    out["liveliness"] = _policy_name("liveliness", get("liveliness", "automatic"))
    out["liveliness_lease_duration"] = _qos_time(
        "liveliness_lease_duration", get("liveliness_lease_duration"))
    out["avoid_ros_namespace_conventions"] = bool(get("avoid_ros_namespace_conventions", False))
    if out["depth"] < 0:
        raise BagError(f"QoS depth {out['depth']} is negative")
    return out


def qos_profiles_yaml(profiles: Iterable[Any]) -> str:
    """YAML text of a list of offered QoS profiles (see qos_profile_dict);
    '' for none -- what ``BagWriter.add_topic(offered_qos_profiles_yaml=)`` takes."""
    dicts = [qos_profile_dict(p) for p in profiles]
    if not dicts:
        return ""
    return yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False).strip()


def _parse_qos_yaml(text: str, topic: str) -> list[dict]:
    if text is None or not str(text).strip():
        return []
    try:
        loaded = yaml.safe_load(str(text))
    except yaml.YAMLError as exc:
        raise BagError(f"offered_qos_profiles of {topic!r} is not YAML: {exc}") from None
    if loaded is None:
        return []
    if isinstance(loaded, dict):
        loaded = [loaded]
    if not isinstance(loaded, list):
        raise BagError(f"offered_qos_profiles of {topic!r} must be a list of profiles, "
                       f"not {type(loaded).__name__}")
    try:
        return [qos_profile_dict(p) for p in loaded]
    except BagError as exc:
        raise BagError(f"offered_qos_profiles of {topic!r}: {exc}") from None


def _qos_list_lenient(text: str) -> list:
    """Parse QoS YAML read from a file, never failing (for metadata)."""
    try:
        return _parse_qos_yaml(text, "?")
    except BagError:
        try:
            loaded = yaml.safe_load(text)
            return loaded if isinstance(loaded, list) else []
        except yaml.YAMLError:
            return []


# ------------------------------------------------------------- rosbag2 metadata

def _metadata_dict(files: list[tuple[str, int, int, int]],
                   topics: list[tuple[TopicInfo, list]],
                   custom_data: dict[str, str] | None) -> dict:
    """files: (relative path, start_ns, end_ns, count); topics: (info, qos list)."""
    counted = [f for f in files if f[3]]
    count = sum(f[3] for f in files)
    start = min((f[1] for f in counted), default=MAX_TIME_NS)
    end = max((f[2] for f in counted), default=MAX_TIME_NS)
    return {
        "version": BAG_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": info.name,
                "type": info.msgtype,
                "serialization_format": SERIALIZATION_FORMAT,
                "offered_qos_profiles": qos,
                "type_description_hash": info.type_hash,
            },
             "message_count": info.message_count}
            for info, qos in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f[0] for f in files],
        "files": [
            {"path": path,
             "starting_time": {"nanoseconds_since_epoch": s if n else MAX_TIME_NS},
             "duration": {"nanoseconds": max(0, e - s) if n else 0},
             "message_count": n}
            for path, s, e, n in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }


def _dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False,
                          allow_unicode=True, width=100000)


def _write_metadata_file(folder: Path, info: dict) -> Path:
    path = folder / METADATA_FILE
    tmp = folder / (METADATA_FILE + ".tmp")
    tmp.write_text(_dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_metadata(path: str | os.PathLike) -> dict:
    """The rosbag2_bagfile_information mapping of a bag folder's metadata.yaml."""
    folder = Path(path)
    meta = folder / METADATA_FILE if folder.is_dir() else folder
    try:
        loaded = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BagError(f"cannot read {meta}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise BagError(f"{meta} is not YAML: {exc}") from None
    if not isinstance(loaded, dict) or not isinstance(
            loaded.get("rosbag2_bagfile_information"), dict):
        raise BagError(f"{meta} has no rosbag2_bagfile_information mapping")
    return loaded["rosbag2_bagfile_information"]


# ----------------------------------------------------------------- the writer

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


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: list
    qos_yaml: str
    type_hash: str
    channel_id: int
    count: int = 0
    sequence: int = 0


class _McapFile:
    """One rosbag2-profile MCAP file being written (shared by BagWriter and
    repair_bag)."""

    def __init__(self, path: Path, chunk_size: int, compression: CompressionType,
                 fsync: bool = False):
        self.path = path
        self._out = _UnbufferedFile(path, fsync=fsync)
        self._writer = Writer(self._out, chunk_size=chunk_size, compression=compression,
                              index_types=IndexType.ALL, use_chunking=True,
                              use_statistics=True, use_summary_offsets=True,
                              enable_crcs=True)
        self._writer.start(profile=PROFILE, library=_LIBRARY)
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

    def file_entry(self, relative: str) -> tuple[str, int, int, int]:
        return (relative, self.start_ns, self.end_ns, self.count)


def _check_folder(folder: Path, overwrite: bool) -> None:
    if folder.exists() and not folder.is_dir():
        raise BagError(f"bag folder {str(folder)!r} exists and is not a folder")
    if not folder.exists():
        return
    entries = sorted(folder.iterdir())
    if not entries:
        return
    if not overwrite:
        raise BagError(f"bag folder {str(folder)!r} exists and is not empty "
                       f"(holds {', '.join(e.name for e in entries[:5])}"
                       f"{', ...' if len(entries) > 5 else ''}); pass overwrite=True "
                       f"to replace a bag there")
    def bag_file(p: Path) -> bool:
        return p.is_file() and (p.name in (METADATA_FILE, METADATA_FILE + ".tmp")
                                or ".mcap" in p.name)
    foreign = [e.name for e in entries if not bag_file(e)]
    if foreign:
        raise BagError(f"bag folder {str(folder)!r} holds files that are not part of a "
                       f"bag ({', '.join(foreign[:5])}); refusing to overwrite it")
    for entry in entries:
        entry.unlink()


class BagWriter:
    """Records CDR messages into a rosbag2 MCAP bag folder.

    ``BagWriter(folder, *, chunk_size=DEFAULT_CHUNK_SIZE, compression="zstd",
    overwrite=False, flush_interval_s=2.0, custom_data=None, prefixes=None,
    fsync=False)``; use as a context manager or call ``close()``.
    """

    def __init__(self, folder: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", overwrite: bool = False,
                 flush_interval_s: float | None = DEFAULT_FLUSH_INTERVAL_S,
                 custom_data: dict[str, str] | None = None, prefixes=None,
                 fsync: bool = False):
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise BagError(f"chunk_size {chunk_size!r} must be a positive number of bytes")
        if compression not in _COMPRESSION:
            raise BagError(f"compression {compression!r} is not one of zstd, lz4, none")
        if flush_interval_s is not None and not flush_interval_s > 0:
            raise BagError(f"flush_interval_s {flush_interval_s!r} must be > 0 or None")
        custom = {}
        for key, value in (custom_data or {}).items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise BagError(f"custom_data entry {key!r}: {value!r} must map str to str")
            custom[key] = value
        self._folder = Path(folder)
        _check_folder(self._folder, overwrite)
        self._folder.mkdir(parents=True, exist_ok=True)
        name = self._folder.resolve().name or "bag"
        self._file_name = f"{name}_0.mcap"
        self._prefixes = prefixes
        self._custom = custom
        self._flush_interval = flush_interval_s
        self._last_flush = time.monotonic()
        self._topics: dict[str, _Topic] = {}
        self._lock = threading.Lock()
        self._writing: set[int] = set()     # thread ids inside write()/add_topic()
        self._close_pending: int | None = None   # thread that must close on leaving
        self._after_close: list = []
        self._closing: int | None = None          # thread inside close()
        self._closed = False
        self._file = _McapFile(self._folder / self._file_name, chunk_size,
                               _COMPRESSION[compression], fsync=fsync)

    # -- properties
    @property
    def folder(self) -> Path:
        return self._folder

    @property
    def mcap_path(self) -> Path:
        return self._folder / self._file_name

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def topics(self) -> dict[str, str]:
        """topic -> msgtype of the topics added so far."""
        return {t.name: t.msgtype for t in self._topics.values()}

    @property
    def message_counts(self) -> dict[str, int]:
        """topic -> messages written so far."""
        return {t.name: t.count for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"BagWriter({str(self._folder)!r}, {state}, {self.message_count} messages)"

    # -- writing
    def _enter(self) -> int:
        ident = threading.get_ident()
        self._writing.add(ident)
        return ident

    def _leave(self, ident: int) -> None:
        self._writing.discard(ident)
        if self._close_pending == ident:
            # the close a signal handler asked for while this thread was in
            # write(): do it now (waits for other writers), then its follow-up
            self._close_pending = None
            self.close()            # runs the follow-ups (may raise, e.g. KeyboardInterrupt)

    def add_topic(self, name: str, msgtype: str, offered_qos_profiles_yaml: str = "",
                  type_hash: str = "", *, message_definition: str | None = None) -> None:
        """Declare a topic before writing to it.

        msgtype: 'pkg/msg/Type' (or 'pkg/Type'); its definition text comes from
        the installed .msg files unless ``message_definition`` is given.
        offered_qos_profiles_yaml: YAML list of the publishers' QoS profiles
        (see qos_profiles_yaml), may be ''.  type_hash: RIHS01 hash; when ''
        it is derived from the installed type description, else left ''.
        Adding a topic again with the same type is a no-op (an empty QoS/hash
        is filled in); with another type it is an error.
        """
        if not isinstance(name, str) or not _TOPIC_RE.match(name) or "//" in name:
            raise BagError(f"topic name {name!r} is not a fully qualified ROS topic name "
                           f"(like '/meteoroid/odom')")
        try:
            normalized = msgdefs.normalize_msgtype(msgtype)
        except msgdefs.MessageDefinitionError as exc:
            raise BagError(f"topic {name!r}: {exc}") from None
        type_hash = _hash_text(type_hash)
        if type_hash and not _HASH_RE.match(type_hash):
            raise BagError(f"topic {name!r}: type hash {type_hash!r} is not 'RIHS01_' "
                           f"followed by 64 lowercase hex digits")
        qos = _parse_qos_yaml(offered_qos_profiles_yaml, name)
        qos_yaml = _dump_yaml(qos).strip() if qos else ""
        ident = self._enter()
        try:
            with self._lock:
                if self._closed:
                    raise BagClosedError(f"bag {str(self._folder)!r} is closed; cannot add "
                                         f"topic {name!r}")
                existing = self._topics.get(name)
                if existing is not None:
                    if existing.msgtype != normalized:
                        raise BagError(f"topic {name!r} was added as {existing.msgtype}, "
                                       f"not {normalized}")
                    return
                if message_definition is None:
                    try:
                        message_definition = msgdefs.message_definition(
                            normalized, self._prefixes)
                    except msgdefs.MessageDefinitionError as exc:
                        raise BagError(f"topic {name!r}: {exc}; pass message_definition= "
                                       f"to give the text yourself") from None
                if not type_hash:
                    try:
                        type_hash = msgdefs.type_hash(normalized, self._prefixes)
                    except msgdefs.MessageDefinitionError:
                        type_hash = ""
                schema_id = self._file.schema(normalized, message_definition)
                channel_id = self._file.channel(name, schema_id, qos_yaml, type_hash)
                self._topics[name] = _Topic(name=name, msgtype=normalized, qos=qos,
                                            qos_yaml=qos_yaml, type_hash=type_hash,
                                            channel_id=channel_id)
        finally:
            self._leave(ident)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Record one CDR message.  log_time_ns: receive time; publish_time_ns:
        send time (defaults to log_time_ns); sequence: defaults to a per-topic
        counter starting at 1."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise BagError(f"message data for {topic!r} must be CDR bytes, "
                           f"not {type(data).__name__}")
        log_time_ns = _check_time(log_time_ns, "log_time_ns", topic)
        publish_time_ns = (log_time_ns if publish_time_ns is None
                           else _check_time(publish_time_ns, "publish_time_ns", topic))
        ident = self._enter()
        try:
            with self._lock:
                if self._closed:
                    raise BagClosedError(f"bag {str(self._folder)!r} is closed; cannot "
                                         f"write to {topic!r}")
                entry = self._topics.get(topic)
                if entry is None:
                    known = ", ".join(sorted(self._topics)) or "none"
                    raise BagError(f"topic {topic!r} was not added to the bag "
                                   f"(added: {known}); call add_topic() first")
                entry.sequence += 1
                seq = entry.sequence if sequence is None else int(sequence)
                if not 0 <= seq < 2**32:
                    raise BagError(f"sequence {seq} of {topic!r} is not a uint32")
                self._file.message(entry.channel_id, bytes(data), log_time_ns,
                                   publish_time_ns, seq)
                entry.count += 1
                if self._flush_interval is not None:
                    now = time.monotonic()
                    if now - self._last_flush >= self._flush_interval:
                        self._file.flush()
                        self._last_flush = now
        finally:
            self._leave(ident)

    def flush(self) -> None:
        """Finish the chunk in progress now (it reaches the OS at once)."""
        with self._lock:
            if not self._closed:
                self._file.flush()
                self._last_flush = time.monotonic()

    def _metadata(self) -> dict:
        topics = [(TopicInfo(t.name, t.msgtype, t.count, t.qos_yaml, t.type_hash), t.qos)
                  for t in self._topics.values()]
        return _metadata_dict([self._file.file_entry(self._file_name)], topics, self._custom)

    def request_close(self, then=None) -> bool:
        """Close now and return True -- or, when called from a signal handler
        that interrupted write()/add_topic() of this same thread, close as
        soon as that call has finished, run ``then()`` after it and return
        False.  (A signal handler should not raise inside write(): the MCAP
        writer would be left mid-record; install_signal_close uses this.)"""
        ident = threading.get_ident()
        if self._closing == ident or (not self._closed and ident in self._writing):
            # mid-write, or a second signal while this thread is closing
            if self._closing != ident:
                self._close_pending = ident
            if then is not None:
                self._after_close.append(then)
            return False
        self.close()
        return True

    def close(self) -> None:
        """Write the summary, footer and metadata.yaml.  Idempotent; safe from
        a signal handler (deferred to the end of an interrupted write())."""
        if self._closed:
            return
        if threading.get_ident() in self._writing:
            # A signal handler interrupted write()/add_topic() of this thread:
            # the mcap writer is mid-record, so close when that call returns.
            self._close_pending = threading.get_ident()
            return
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._closing = threading.get_ident()
            try:
                info = self._metadata()
                self._file.finish(_dump_yaml(info).strip())
                _write_metadata_file(self._folder, info)
            finally:
                self._closing = None
        then, self._after_close = self._after_close, []
        for callback in then:
            callback()              # follow-ups of deferred requests; may raise


def _hash_text(type_hash: Any) -> str:
    """A type hash as text: '' / None, 'RIHS01_...' or an object with rclpy
    TypeHash's ``version`` and ``value`` (bytes); an unset one gives ''."""
    if type_hash is None:
        return ""
    if isinstance(type_hash, str):
        return type_hash.strip()
    version, value = getattr(type_hash, "version", None), getattr(type_hash, "value", None)
    if isinstance(version, int) and isinstance(value, (bytes, bytearray)):
        if version != 1 or not any(value):
            return ""
        return f"RIHS01_{bytes(value).hex()}"
    return str(type_hash).strip()


def _check_time(value: Any, what: str, topic: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise BagError(f"{what} {value!r} of {topic!r} must be an integer number of "
                       f"nanoseconds")
    value = int(value)
    if not 0 <= value < 2**64:
        raise BagError(f"{what} {value} of {topic!r} is outside 0..2**64-1 ns")
    return value


def install_signal_close(writer: BagWriter,
                         signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM)):
    """Close ``writer`` when one of ``signals`` arrives, then hand the signal
    on to the handler that was there before (SIGINT's default raises
    KeyboardInterrupt; a default SIGTERM then ends the process by the signal;
    an ignored signal stays ignored).  Must be called from the main thread.
    Returns a function that restores the previous handlers."""
    if threading.current_thread() is not threading.main_thread():
        raise BagError("install_signal_close() must be called from the main thread")
    previous: dict[int, Any] = {}

    def handler(signum, frame):
        def chain() -> None:
            old = previous.get(signum, signal.SIG_DFL)
            if callable(old):
                old(signum, frame)          # SIGINT's default raises KeyboardInterrupt
            elif old == signal.SIG_IGN:
                return
            else:                           # SIG_DFL (or None): die by the signal
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)

        # closed now -> chain now; else the interrupted write() closes and
        # then chains, so nothing is raised while the MCAP writer is mid-record
        if writer.request_close(then=chain):
            chain()

    for signum in signals:
        previous[signum] = signal.signal(signum, handler)

    def restore() -> None:
        for signum, old in previous.items():
            signal.signal(signum, old if old is not None else signal.SIG_DFL)

    return restore


# ----------------------------------------------------------------- the reader

class _Scan:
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
        self.error: str | None = None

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


def _schema_name(schemas: dict[int, Schema], channel: Channel) -> str:
    schema = schemas.get(channel.schema_id)
    return schema.name if schema is not None else ""


def read_bag(path: str | os.PathLike, *, topics: Iterable[str] | None = None
             ) -> Iterator[BagMessage]:
    """Every message of a bag folder or .mcap file, in file order.

    Works on complete bags and on files whose recorder died (it stops after
    the last complete chunk).  ``topics`` limits it to those topics."""
    wanted = None if topics is None else set(topics)
    for file in mcap_files(path):
        scan = _Scan(file)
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
                channels[record.id] = (record.topic, _schema_name(schemas, record))
        _check_profile(scan)


def _check_profile(scan: _Scan) -> None:
    if scan.header is not None and scan.header.profile != PROFILE:
        raise BagError(f"{scan.path} has MCAP profile {scan.header.profile!r}, not "
                       f"{PROFILE!r}: not a rosbag2 file")


@dataclass
class _FileSummary:
    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start: int = MAX_TIME_NS
    end: int = 0
    count: int = 0
    complete: bool = False
    lost_bytes: int = 0


def _summarise(file: Path, keep=None) -> _FileSummary:
    """Scan a file: schemas, channels, per-channel counts and times.
    ``keep(record)`` is called for every record (used by repair_bag)."""
    summary = _FileSummary(file)
    scan = _Scan(file)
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
    _check_profile(scan)
    summary.complete = scan.complete
    summary.lost_bytes = max(0, scan.size - scan.good_bytes) if not scan.complete else 0
    return summary


def _fast_summary(file: Path) -> _FileSummary | None:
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
    out = _FileSummary(file, schemas=dict(summary.schemas), channels=dict(summary.channels),
                       counts=dict(stats.channel_message_counts), count=stats.message_count,
                       complete=True)
    if stats.message_count:
        out.start, out.end = stats.message_start_time, stats.message_end_time
    return out


def bag_info(path: str | os.PathLike) -> BagInfo:
    """Topics, counts, times and state of a bag folder or .mcap file, from
    the files themselves (the summary of complete files, else a scan)."""
    files = mcap_files(path)
    topics: dict[str, TopicInfo] = {}
    start, end, count, complete, lost = MAX_TIME_NS, 0, 0, True, 0
    for file in files:
        summary = _fast_summary(file) or _summarise(file)
        complete &= summary.complete
        lost += summary.lost_bytes
        count += summary.count
        if summary.count:
            start, end = min(start, summary.start), max(end, summary.end)
        for cid, chan in sorted(summary.channels.items()):
            n = summary.counts.get(cid, 0)
            old = topics.get(chan.topic)
            topics[chan.topic] = TopicInfo(
                name=chan.topic, msgtype=_schema_name(summary.schemas, chan),
                message_count=n + (old.message_count if old else 0),
                offered_qos_profiles=chan.metadata.get("offered_qos_profiles", ""),
                type_hash=chan.metadata.get("topic_type_hash", ""))
    if not count:
        start = end = 0
    return BagInfo(path=Path(path), files=files, topics=topics, message_count=count,
                   start_time_ns=start, end_time_ns=end, complete=complete, lost_bytes=lost)


def bag_topics(path: str | os.PathLike) -> dict[str, tuple[str, int]]:
    """topic -> (msgtype, message count) of a bag folder or .mcap file."""
    return {name: (t.msgtype, t.message_count) for name, t in bag_info(path).topics.items()}


# ----------------------------------------------------------------- repairing

def _rewrite(file: Path, chunk_size: int) -> tuple[_FileSummary, Path, _McapFile]:
    """Copy the readable records of ``file`` into a new complete MCAP file."""
    tmp = file.with_name(file.name + ".repairing")
    if tmp.exists():
        tmp.unlink()
    out = _McapFile(tmp, chunk_size, CompressionType.ZSTD)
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
        summary = _summarise(file, keep)
    except BaseException:
        out.abandon()
        tmp.unlink(missing_ok=True)
        raise
    return summary, tmp, out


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
        summary = _fast_summary(file)
        if summary is None:
            summary, tmp, out = _rewrite(file, chunk_size)
            lost += summary.lost_bytes
            own: dict[str, tuple[TopicInfo, list]] = {}
            _collect(summary, own)
            out.finish(_dump_yaml(_metadata_dict(
                [(file.name, summary.start, summary.end, summary.count)],
                list(own.values()), None)).strip())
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
    _write_metadata_file(folder, _metadata_dict(entries, list(topics.values()), custom))
    info = bag_info(folder if path.is_dir() else path)
    return BagInfo(path=info.path, files=info.files, topics=info.topics,
                   message_count=info.message_count, start_time_ns=info.start_time_ns,
                   end_time_ns=info.end_time_ns, complete=info.complete, lost_bytes=lost)


def _collect(summary: _FileSummary, topics: dict[str, tuple[TopicInfo, list]]) -> None:
    for cid, chan in sorted(summary.channels.items()):
        n = summary.counts.get(cid, 0)
        qos_text = chan.metadata.get("offered_qos_profiles", "")
        old = topics.get(chan.topic)
        info = TopicInfo(name=chan.topic, msgtype=_schema_name(summary.schemas, chan),
                         message_count=n + (old[0].message_count if old else 0),
                         offered_qos_profiles=qos_text,
                         type_hash=chan.metadata.get("topic_type_hash", ""))
        topics[chan.topic] = (info, _qos_list_lenient(qos_text))
