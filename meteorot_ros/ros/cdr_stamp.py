"""The stamp at the head of a recorded message's CDR, without decoding it.

With use_sim_time the recorder writes bag log times on the stamps' axis
(`statistics_node`): the later of its clock and the message's own stamp,
which every recorded type carries first (a std_msgs/Header, or a Clock's
time).
"""

from __future__ import annotations

import struct

_STAMPED_FIRST = ("std_msgs/Header", "builtin_interfaces/Time")


def leading_stamp_ns(msg_class) -> bool:
    """Whether the CDR of `msg_class` starts with a time (a std_msgs/Header,
    or a builtin_interfaces/Time as rosgraph_msgs/Clock does)."""
    fields = list(msg_class.get_fields_and_field_types().values())
    return bool(fields) and fields[0] in _STAMPED_FIRST


def cdr_stamp_ns(data) -> int | None:
    """The leading builtin_interfaces/Time of a CDR message [ns] (its
    header.stamp, or a Clock's clock): two 32-bit integers right after the
    4-byte encapsulation header; None for bytes too short to hold one."""
    if len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    ns = sec * 1_000_000_000 + nanosec
    return ns if ns > 0 else None
