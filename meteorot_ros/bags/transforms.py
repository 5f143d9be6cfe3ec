"""tf2_msgs/msg/TFMessage without tf2_msgs: its CDR bytes, schema and QoS, ROS-free.

tf2_msgs is not on PyPI, so a recorder without a ROS installation cannot
serialize a TFMessage through rclpy. It is a sequence of
geometry_msgs/TransformStamped, and this module writes (and reads back) its
CDR encoding directly: the little-endian plain-CDR encapsulation rmw_fastrtps
uses (header 00 01 00 00), alignment counted from the first byte after the
header, strings as uint32 length (NUL included) + bytes + NUL. The schema
text and the RIHS01 hash come from `message_definitions` (the .msg text is
embedded there), the same way as every other type's.

The offered QoS recorded with the topics is what tf2_ros offers:
`/tf` RELIABLE, VOLATILE, KEEP_LAST(100) (TransformBroadcaster) and
`/tf_static` RELIABLE, TRANSIENT_LOCAL, KEEP_LAST(1)
(StaticTransformBroadcaster), so that `ros2 bag play` republishes
/tf_static latched, as rosbag2 does.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["TF_MESSAGE", "TF_QOS", "TF_STATIC_QOS", "Transform", "decode_tf_message",
           "encode_tf_message", "odometry_tf_message"]

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_ENCAPSULATION = b"\x00\x01\x00\x00"          # CDR_LE, options 0

TF_QOS = {"history": "keep_last", "depth": 100, "reliability": "reliable",
          "durability": "volatile"}
TF_STATIC_QOS = {"history": "keep_last", "depth": 1, "reliability": "reliable",
                 "durability": "transient_local"}


@dataclass(frozen=True)
class Transform:
    """One geometry_msgs/TransformStamped: child's pose in the parent frame."""

    stamp_ns: int
    parent: str                                # header.frame_id
    child: str                                 # child_frame_id
    translation: tuple                         # (x, y, z) [m]
    rotation: tuple                            # unit quaternion (x, y, z, w)


class _Writer:
    def __init__(self):
        self.buf = bytearray()

    def align(self, n: int):
        self.buf += b"\x00" * (-len(self.buf) % n)

    def pack(self, fmt: str, *values, align: int):
        self.align(align)
        self.buf += struct.pack("<" + fmt, *values)

    def string(self, text: str):
        data = text.encode("utf-8") + b"\x00"
        self.pack("I", len(data), align=4)
        self.buf += data


def encode_tf_message(transforms) -> bytes:
    """The CDR bytes (encapsulation header included) of a TFMessage."""
    w = _Writer()
    transforms = list(transforms)
    w.pack("I", len(transforms), align=4)
    for t in transforms:
        ns = int(t.stamp_ns)
        w.pack("iI", ns // 1_000_000_000, ns % 1_000_000_000, align=4)
        w.string(t.parent)
        w.string(t.child)
        w.pack("3d", *(float(v) for v in t.translation), align=8)
        w.pack("4d", *(float(v) for v in t.rotation), align=8)
    return _ENCAPSULATION + bytes(w.buf)


def decode_tf_message(data: bytes) -> list[Transform]:
    """Inverse of `encode_tf_message` (any little-endian CDR TFMessage)."""
    data = bytes(data)
    if data[:2] != b"\x00\x01":
        raise ValueError("not a little-endian CDR message")
    body = memoryview(data)[4:]
    pos = 0

    def take(fmt: str, align: int):
        nonlocal pos
        pos += -pos % align
        values = struct.unpack_from("<" + fmt, body, pos)
        pos += struct.calcsize("<" + fmt)
        return values

    def string() -> str:
        nonlocal pos
        (n,) = take("I", 4)
        text = bytes(body[pos:pos + n - 1]).decode("utf-8")
        pos += n
        return text

    (count,) = take("I", 4)
    out = []
    for _ in range(count):
        sec, nanosec = take("iI", 4)
        parent, child = string(), string()
        translation = take("3d", 8)
        rotation = take("4d", 8)
        out.append(Transform(sec * 1_000_000_000 + nanosec, parent, child, translation,
                             rotation))
    return out


def odometry_tf_message(odometry) -> bytes:
    """The CDR bytes of the TFMessage holding one nav_msgs/Odometry's pose,
    straight from the Odometry's CDR bytes (either byte order), without
    decoding the message: header.stamp, header.frame_id as the parent,
    child_frame_id, pose.pose as the transform. The same bytes as
    `encode_tf_message` of that transform, at a few microseconds a message
    where a decode and an encode cost about 80 (the recorder writes one per
    recorded Odometry)."""
    data = memoryview(odometry).cast("B")
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError("not a plain CDR message (encapsulation header "
                         f"{bytes(data[:4]).hex() or 'missing'})")
    order = "<" if data[1] == 1 else ">"
    try:
        sec, nanosec, n = struct.unpack_from(order + "iII", data, 4)
        pos = 16 + n                                  # past header.frame_id
        frame_id = data[16:pos]
        pos += -(pos - 4) % 4
        (n,) = struct.unpack_from(order + "I", data, pos)
        child = data[pos + 4:pos + 4 + n]
        pos += 4 + n
        pos += -(pos - 4) % 8
        pose = struct.unpack_from(order + "7d", data, pos)     # position, orientation
    except struct.error:
        raise ValueError(f"an Odometry's CDR cannot be {len(data)} bytes long") from None
    out = bytearray(_ENCAPSULATION)
    out += struct.pack("<IiII", 1, sec, nanosec, len(frame_id))
    out += frame_id
    out += b"\x00" * (-(len(out) - 4) % 4)
    out += struct.pack("<I", len(child))
    out += child
    out += b"\x00" * (-(len(out) - 4) % 8)
    out += struct.pack("<7d", *pose)
    return bytes(out)
