"""Shared sample data of the bag tests (not a test module).

Real ROS 2 messages serialized by rclpy (no rclpy.init, no DDS), a plan of
interleaved messages on seven topics, the one CDR serialization of each,
and helpers to write a bag from the plan and compare decoded fields.
"""

import array
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from rclpy.serialization import serialize_message

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (InertiaStamped, Point, PoseStamped, Vector3,
                               WrenchStamped)
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from meteorot_ros.bags.writer import BagWriter


REPO = Path(__file__).resolve().parents[2]


T0 = 1_700_000_000_000_000_000


SEP = "=" * 80


TOPICS = {
    "/meteoroid/pose": "geometry_msgs/msg/PoseStamped",
    "/meteoroid/odom": "nav_msgs/msg/Odometry",
    "/meteoroid/wrench": "geometry_msgs/msg/WrenchStamped",
    "/meteoroid/inertia": "geometry_msgs/msg/InertiaStamped",
    "/meteoroid/marker": "visualization_msgs/msg/Marker",
    "/statistics/summary": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}


QOS = [{"history": "keep_last", "depth": 50, "reliability": "reliable",
        "durability": "volatile"}]


def stamp(i):
    return Time(sec=1000 + i, nanosec=(i * 7919) % 1_000_000_000)


def make_message(topic, i):
    """A message for `topic` whose every field depends on i."""
    frame = f"meteoroid_{i}"
    if topic == "/meteoroid/pose":
        m = PoseStamped()
        m.header.stamp, m.header.frame_id = stamp(i), "comet"
        m.pose.position.x, m.pose.position.y, m.pose.position.z = i * 1.5, -i / 3, 1e7 + i
        m.pose.orientation.x, m.pose.orientation.w = 0.6, 0.8
        return m
    if topic == "/meteoroid/odom":
        m = Odometry()
        m.header.stamp, m.header.frame_id, m.child_frame_id = stamp(i), "comet", frame
        m.pose.pose.position.x = float(i)
        m.pose.covariance = [float(k * i) for k in range(36)]
        m.twist.twist.angular.z, m.twist.twist.linear.x = 2 * np.pi * i, -0.25 * i
        m.twist.covariance = [float(-k) for k in range(36)]
        return m
    if topic == "/meteoroid/wrench":
        m = WrenchStamped()
        m.header.stamp, m.header.frame_id = stamp(i), frame
        m.wrench.force = Vector3(x=1e-6 * i, y=2.0, z=-3.0)
        m.wrench.torque = Vector3(x=-1e-9 * i, y=0.0, z=5.5)
        return m
    if topic == "/meteoroid/inertia":
        m = InertiaStamped()
        m.header.stamp, m.header.frame_id = stamp(i), frame
        m.inertia.m = 1e-3 * (i + 1)
        m.inertia.com = Vector3(x=0.0, y=0.0, z=0.0)
        m.inertia.ixx, m.inertia.iyy, m.inertia.izz = 1e-9 * i, 2e-9 * i, 3e-9 * i
        m.inertia.ixy = 1e-12
        return m
    if topic == "/meteoroid/marker":
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp(i), "comet"
        m.ns, m.id, m.type, m.action = "meteoroids", i, Marker.TRIANGLE_LIST, Marker.ADD
        m.pose.position.z = float(i)
        m.pose.orientation.w = 1.0
        m.scale = Vector3(x=1.0, y=1.0, z=1.0)
        m.color = ColorRGBA(r=0.5, g=0.25, b=1.0, a=1.0)
        m.lifetime = Duration(sec=3, nanosec=500)
        m.frame_locked = bool(i % 2)
        m.points = [Point(x=float(k), y=float(k * i), z=-1.0) for k in range(6)]
        m.colors = [ColorRGBA(r=0.5, g=0.5, b=0.125 * (k % 8), a=1.0) for k in range(6)]
        m.text = f"meteoroid {i}"
        m.mesh_file.filename = "body.stl"
        m.mesh_file.data = bytes(range(i % 7, 40))
        return m
    if topic == "/statistics/summary":
        m = DiagnosticArray()
        m.header.stamp = stamp(i)
        m.status = [DiagnosticStatus(level=bytes([k % 3]), name=f"config {k}",
                                     message="ok", hardware_id="meteorot",
                                     values=[KeyValue(key="n", value=str(i)),
                                             KeyValue(key="median_f_hz", value="0.125")])
                    for k in range(3)]
        return m
    if topic == "/clock":
        return Clock(clock=stamp(i))
    raise AssertionError(topic)


def message_plan(n_per_topic=12):
    """(topic, msg, log_ns, publish_ns), interleaved, strictly increasing log times."""
    plan = []
    k = 0
    for i in range(n_per_topic):
        for topic in TOPICS:
            k += 1
            log = T0 + k * 1_000_003
            plan.append((topic, make_message(topic, i), log, log - 5_000 - i))
    return plan


_CDR = {}


def cdr(msg):
    """The one serialization of a plan message (CDR padding bytes are not
    deterministic between serialize_message calls, so compare with these)."""
    key = id(msg)
    if key not in _CDR:
        _CDR[key] = (msg, serialize_message(msg))
    return _CDR[key][1]


def write_bag(folder, plan, **kwargs):
    with BagWriter(folder, **kwargs) as writer:
        for topic, msgtype in TOPICS.items():
            writer.add_topic(topic, msgtype, yaml.safe_dump(QOS))
        for topic, msg, log, pub in plan:
            writer.write(topic, cdr(msg), log, pub)
    return writer


def assert_same(ros, other, path="msg"):
    """Compare an rclpy message field by field with a decoded one (rosbags
    dataclass or mcap_ros2 dynamic object)."""
    if hasattr(ros, "get_fields_and_field_types"):
        for name in ros.get_fields_and_field_types():
            assert_same(getattr(ros, name), getattr(other, name), f"{path}.{name}")
        return
    if isinstance(ros, (bytes, bytearray)) and isinstance(other, (int, np.integer)):
        assert list(ros) == [int(other)], path          # a single `byte`
        return
    if isinstance(ros, (list, tuple, array.array, np.ndarray, bytes, bytearray)):
        ros_items = list(ros)
        other_items = list(other) if not isinstance(other, (bytes, bytearray)) else list(other)
        assert len(ros_items) == len(other_items), path
        for k, (a, b) in enumerate(zip(ros_items, other_items)):
            assert_same(a, b, f"{path}[{k}]")
        return
    if isinstance(other, np.generic):
        other = other.item()
    assert ros == other, f"{path}: {ros!r} != {other!r}"


def chunk_ends(mcap_path):
    """[(end offset of each chunk record, last log time in it)]."""
    with open(mcap_path, "rb") as handle:
        summary = make_reader(handle).get_summary()
    return [(ci.chunk_start_offset + ci.chunk_length, ci.message_end_time)
            for ci in summary.chunk_indexes]
