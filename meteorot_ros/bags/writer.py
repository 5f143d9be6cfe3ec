"""The bag writer: ``BagWriter`` records CDR messages into a bag folder.

Chunked (zstd) and indexed MCAP, written unbuffered (see ``mcap_file``): a
chunk is finished when it holds ``chunk_size`` bytes or ``flush_interval_s``
seconds after the last one.  ``close()`` writes the rosbag2 Metadata
record, the summary and footer, then metadata.yaml (atomically).  It is
idempotent, thread-safe and may be called from a Python signal handler:
when the handler interrupted a ``write()`` of the same thread, the close is
deferred to the end of that ``write()`` (see ``signals`` for the handlers).

A write that fails (a full disk: ENOSPC, or any OSError) stops the
recording: the writer closes its file where it is (no summary: the disk is
full and the MCAP writer is mid-record), writes no metadata.yaml, and raises
``BagWriteError`` (an OSError) whose one line names the file, the error and
the messages written; ``write_error`` keeps it and later calls are refused
with it.  The file's complete chunks are recovered by ``repair_bag``
(``meteorot bag repair``).  A failure while closing is reported the same way.

Messages cross this module as serialized CDR bytes (what a ``raw=True``
subscription hands over and ``rclpy.serialization`` produces).
"""

from __future__ import annotations

import numbers
import os
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from meteorot_ros.bags import message_definitions as msgdefs
from meteorot_ros.bags.conventions import DEFAULT_CHUNK_SIZE, METADATA_FILE
from meteorot_ros.bags.errors import BagClosedError, BagError, BagWriteError
from meteorot_ros.bags.mcap_file import COMPRESSION, McapFile
from meteorot_ros.bags.metadata import dump_yaml, metadata_dict, write_metadata_file
from meteorot_ros.bags.qos import parse_qos_yaml
from meteorot_ros.bags.records import TopicInfo

__all__ = ["BagWriter", "DEFAULT_FLUSH_INTERVAL_S"]

DEFAULT_FLUSH_INTERVAL_S = 2.0
_HASH_RE = re.compile(r"^RIHS01_[0-9a-f]{64}$")
_TOPIC_RE = re.compile(r"^/[A-Za-z0-9_~{}/]*$")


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
        if compression not in COMPRESSION:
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
        self._write_error: BagWriteError | None = None
        self._file = McapFile(self._folder / self._file_name, chunk_size,
                               COMPRESSION[compression], fsync=fsync)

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
    def write_error(self) -> BagWriteError | None:
        """The error that stopped the recording, or None."""
        return self._write_error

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
    def _check_open(self, what: str) -> None:
        """Refuse `what` on a closed bag: with the write error that closed it,
        else BagClosedError. Called with the lock held."""
        if self._closed:
            if self._write_error is not None:
                raise self._write_error
            raise BagClosedError(f"bag {str(self._folder)!r} is closed; cannot {what}")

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
        qos = parse_qos_yaml(offered_qos_profiles_yaml, name)
        qos_yaml = dump_yaml(qos).strip() if qos else ""
        ident = self._enter()
        try:
            with self._lock:
                self._check_open(f"add topic {name!r}")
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
                try:
                    schema_id = self._file.schema(normalized, message_definition)
                    channel_id = self._file.channel(name, schema_id, qos_yaml, type_hash)
                except OSError as exc:
                    raise self._failed(exc, f"adding topic {name!r}") from None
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
                self._check_open(f"write to {topic!r}")
                entry = self._topics.get(topic)
                if entry is None:
                    known = ", ".join(sorted(self._topics)) or "none"
                    raise BagError(f"topic {topic!r} was not added to the bag "
                                   f"(added: {known}); call add_topic() first")
                entry.sequence += 1
                seq = entry.sequence if sequence is None else int(sequence)
                if not 0 <= seq < 2**32:
                    raise BagError(f"sequence {seq} of {topic!r} is not a uint32")
                try:
                    self._file.message(entry.channel_id, bytes(data), log_time_ns,
                                       publish_time_ns, seq)
                    entry.count += 1
                    if self._flush_interval is not None:
                        now = time.monotonic()
                        if now - self._last_flush >= self._flush_interval:
                            self._file.flush()
                            self._last_flush = now
                except OSError as exc:
                    raise self._failed(exc, f"writing to {topic!r}") from None
        finally:
            self._leave(ident)

    def flush(self) -> None:
        """Finish the chunk in progress now (it reaches the OS at once)."""
        with self._lock:
            if self._write_error is not None:
                raise self._write_error
            if not self._closed:
                try:
                    self._file.flush()
                except OSError as exc:
                    raise self._failed(exc, "flushing") from None
                self._last_flush = time.monotonic()

    def _failed(self, exc: OSError, doing: str, *, closing: bool = False) -> BagWriteError:
        """Stop recording after a failed write (the lock is held): close the
        file as it is and build the one-line BagWriteError."""
        self._closed = True
        try:
            self._file.abandon()
        except OSError:
            pass
        target = exc.filename or self.mcap_path
        reason = exc.strerror or str(exc)
        code = f"[Errno {exc.errno}] " if exc.errno else ""
        written = self.message_count
        what = ("the bag's last chunk, summary or metadata.yaml may be missing"
                if closing else "recording stopped")
        error = BagWriteError(
            f"cannot write bag {str(self._folder)!r}: {code}{reason} ({target}) while "
            f"{doing}, after {written:,} message{'s' if written != 1 else ''}; {what}; "
            f"`meteorot bag repair {self._folder}` recovers the messages of its complete "
            f"chunks", exc, written)
        self._write_error = error
        return error

    def _metadata(self) -> dict:
        topics = [(TopicInfo(t.name, t.msgtype, t.count, t.qos_yaml, t.type_hash), t.qos)
                  for t in self._topics.values()]
        return metadata_dict([self._file.file_entry(self._file_name)], topics, self._custom)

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
                try:
                    self._file.finish(dump_yaml(info).strip())
                except OSError as exc:
                    raise self._failed(exc, "closing it", closing=True) from None
                try:
                    write_metadata_file(self._folder, info)
                except OSError as exc:
                    (self._folder / (METADATA_FILE + ".tmp")).unlink(missing_ok=True)
                    raise self._failed(exc, f"writing {METADATA_FILE}",
                                       closing=True) from None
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
