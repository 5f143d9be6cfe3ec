"""The frozen records the bag API hands out.

``BagMessage`` (one message as ``read_bag`` yields it), ``TopicInfo`` (one
topic: type, count, QoS, type hash) and ``BagInfo`` (what ``bag_info``
tells about a bag).  Plain data, no behaviour beyond ``duration_ns``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["BagInfo", "BagMessage", "TopicInfo"]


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
    complete: bool                      # every file has its footer, metadata.yaml agrees
    lost_bytes: int = 0                 # bytes after the last readable record

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_time_ns - self.start_time_ns)
