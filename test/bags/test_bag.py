"""meteorot_ros.bags.bag: rosbag2 MCAP bags, checked with independent readers.

Messages are real ROS 2 messages serialized by rclpy (no rclpy.init, no DDS);
the bags are read back with `rosbags` (folder and bare .mcap),
`mcap_ros2.decoder` and the module's own reader.
"""

import array
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (InertiaStamped, Point, PoseStamped, Vector3,
                               WrenchStamped)
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from meteorot_ros.bags import bag
from meteorot_ros.bags import message_definitions as md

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
    with bag.BagWriter(folder, **kwargs) as writer:
        for topic, msgtype in TOPICS.items():
            writer.add_topic(topic, msgtype, yaml.safe_dump(QOS))
        for topic, msg, log, pub in plan:
            writer.write(topic, cdr(msg), log, pub)
    return writer


# ------------------------------------------------------------ comparing fields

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


@pytest.fixture(scope="module")
def plan():
    return message_plan()


@pytest.fixture(scope="module")
def complete_bag(tmp_path_factory, plan):
    folder = tmp_path_factory.mktemp("bags") / "run1"
    writer = write_bag(folder, plan, chunk_size=4096)
    assert writer.closed
    return folder


# ----------------------------------------------------------- complete bags

def test_layout_and_writer_counts(complete_bag, plan):
    assert sorted(p.name for p in complete_bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    counts = {}
    for topic, *_ in plan:
        counts[topic] = counts.get(topic, 0) + 1
    assert bag.bag_topics(complete_bag) == {t: (TOPICS[t], counts[t]) for t in TOPICS}
    assert bag.bag_topics(complete_bag / "run1_0.mcap") == bag.bag_topics(complete_bag)


def test_rosbags_reads_folder_and_bare_mcap_field_by_field(complete_bag, plan):
    for path in (complete_bag, complete_bag / "run1_0.mcap"):
        with AnyReader([path]) as reader:
            assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
            got = [(c.topic, ts, reader.deserialize(raw, c.msgtype))
                   for c, ts, raw in reader.messages()]
        assert len(got) == len(plan)
        for (topic, msg, log, _), (rtopic, ts, decoded) in zip(plan, got):
            assert (rtopic, ts) == (topic, log)
            assert_same(msg, decoded, topic)


def test_rosbags_sees_metadata_qos_and_hashes(complete_bag):
    with AnyReader([complete_bag]) as reader:
        for conn in reader.connections:
            assert conn.digest == md.type_hash(TOPICS[conn.topic])
            (qos,) = conn.ext.offered_qos_profiles
            assert (qos.history.name, qos.depth, qos.reliability.name,
                    qos.durability.name) == ("KEEP_LAST", 50, "RELIABLE", "VOLATILE")
        assert reader.message_count == 7 * 12


def test_mcap_ros2_decoder_decodes_every_message(complete_bag, plan):
    with open(complete_bag / "run1_0.mcap", "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(plan)
    for (topic, msg, log, pub), (schema, channel, message, obj) in zip(plan, decoded):
        assert channel.topic == topic and schema.name == TOPICS[topic]
        assert (message.log_time, message.publish_time) == (log, pub)
        assert_same(msg, obj, topic)


def test_own_reader_gives_bytes_times_and_sequences(complete_bag, plan):
    got = list(bag.read_bag(complete_bag))
    assert len(got) == len(plan)
    seq = {}
    for (topic, msg, log, pub), m in zip(plan, got):
        seq[topic] = seq.get(topic, 0) + 1
        assert (m.topic, m.msgtype, m.log_time_ns, m.publish_time_ns, m.sequence) == (
            topic, TOPICS[topic], log, pub, seq[topic])
        assert m.data == cdr(msg)
        assert_same(msg, deserialize_message(m.data, type(msg)), topic)
    only = list(bag.read_bag(complete_bag / "run1_0.mcap", topics=["/clock"]))
    assert [m.topic for m in only] == ["/clock"] * 12


def test_mcap_records_follow_rosbag2_conventions(complete_bag):
    with open(complete_bag / "run1_0.mcap", "rb") as handle:
        reader = make_reader(handle)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == "ros2"
    assert len(summary.chunk_indexes) > 3                      # chunked ...
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)   # ... and indexed
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(TOPICS.values())
    for name, schema in schemas.items():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == md.message_definition(name)
    pose = schemas["geometry_msgs/msg/PoseStamped"].data.decode()
    assert pose.startswith(md.find_msg_file("geometry_msgs/msg/PoseStamped").read_text()
                           + f"\n{SEP}\nMSG: std_msgs/Header\n")
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channel.metadata["topic_type_hash"] == md.type_hash(TOPICS[channel.topic])
        assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["depth"] == 50
    (record,) = [m for m in metadata if m.name == "rosbag2"]
    embedded = yaml.safe_load(record.metadata["serialized_metadata"])
    on_disk = yaml.safe_load((complete_bag / "metadata.yaml").read_text())
    assert embedded == on_disk["rosbag2_bagfile_information"]


def test_metadata_yaml_has_every_rosbag2_key(complete_bag, plan):
    info = bag.read_metadata(complete_bag)
    assert set(info) == {"version", "storage_identifier", "duration", "starting_time",
                         "message_count", "topics_with_message_count", "compression_format",
                         "compression_mode", "relative_file_paths", "files", "custom_data",
                         "ros_distro"}
    logs = [log for _, _, log, _ in plan]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["message_count"] == len(plan)
    assert info["starting_time"] == {"nanoseconds_since_epoch": min(logs)}
    assert info["duration"] == {"nanoseconds": max(logs) - min(logs)}
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    assert info["files"] == [{"path": "run1_0.mcap",
                              "starting_time": {"nanoseconds_since_epoch": min(logs)},
                              "duration": {"nanoseconds": max(logs) - min(logs)},
                              "message_count": len(plan)}]
    assert (info["compression_format"], info["compression_mode"]) == ("", "")
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(TOPICS)
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert set(meta) == {"name", "type", "serialization_format", "offered_qos_profiles",
                             "type_description_hash"}
        assert meta["type"] == TOPICS[name] and meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == md.type_hash(TOPICS[name])
        (qos,) = meta["offered_qos_profiles"]
        assert qos["history"] == "keep_last" and qos["deadline"] == {
            "sec": 9223372036, "nsec": 854775807}
        assert entry["message_count"] == 12


def test_type_hash_matches_the_installed_type_description(complete_bag):
    import json
    data = json.loads(md.find_msg_file("nav_msgs/msg/Odometry", suffix=".json").read_text())
    want = next(h["hash_string"] for h in data["type_hashes"]
                if h["type_name"] == "nav_msgs/msg/Odometry")
    assert bag.bag_info(complete_bag).topics["/meteoroid/odom"].type_hash == want


def test_uninstalled_type_with_given_definition_and_empty_hash(tmp_path):
    folder = tmp_path / "custom"
    cdr = [b"\x00\x01\x00\x00" + np.array([x], "<f8").tobytes() for x in (1.5, -2.25)]
    with bag.BagWriter(folder) as writer:
        writer.add_topic("/thing", "fake_msgs/msg/Thing", "", "",
                         message_definition="float64 x\n")
        for k, data in enumerate(cdr):
            writer.write("/thing", data, T0 + k)
    info = bag.read_metadata(folder)
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert meta["type_description_hash"] == "" and meta["offered_qos_profiles"] == []
    with AnyReader([folder]) as reader:
        values = [reader.deserialize(raw, c.msgtype).x for c, _, raw in reader.messages()]
    assert values == [1.5, -2.25]
    assert [m.publish_time_ns for m in bag.read_bag(folder)] == [T0, T0 + 1]


def test_qos_from_rclpy_profiles_and_numeric_yaml(tmp_path):
    from rclpy.duration import Duration as RclDuration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    profile = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=RclDuration(seconds=2, nanoseconds=5))
    text = bag.qos_profiles_yaml([profile])
    (d,) = yaml.safe_load(text)
    assert (d["history"], d["depth"], d["reliability"], d["durability"]) == (
        "keep_last", 7, "best_effort", "transient_local")
    assert d["deadline"] == {"sec": 2, "nsec": 5}
    numeric = yaml.safe_dump([{"history": 1, "depth": 3, "reliability": 2, "durability": 1,
                               "liveliness": 1}])
    with bag.BagWriter(tmp_path / "q") as writer:
        writer.add_topic("/a", "rosgraph_msgs/Clock", text)
        writer.add_topic("/b", "rosgraph_msgs/Clock", numeric)
        writer.write("/a", serialize_message(Clock()), T0)
        writer.write("/b", serialize_message(Clock()), T0 + 1)
    with AnyReader([tmp_path / "q"]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        assert len(list(reader.messages())) == 2     # yaml and channel QoS agree
    assert qos["/a"].reliability.name == "BEST_EFFORT" and qos["/a"].depth == 7
    assert qos["/b"].reliability.name == "BEST_EFFORT"
    assert qos["/b"].durability.name == "TRANSIENT_LOCAL" and qos["/b"].depth == 3


def test_rclpy_type_hash_object_is_accepted(tmp_path):
    from rclpy.type_hash import TypeHash
    value = bytes.fromhex(md.type_hash("rosgraph_msgs/msg/Clock")[7:])
    with bag.BagWriter(tmp_path / "h") as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", "", TypeHash(1, value))
        writer.add_topic("/unset", "rosgraph_msgs/msg/Clock", "", TypeHash())
    topics = bag.bag_info(tmp_path / "h").topics
    assert topics["/clock"].type_hash == md.type_hash("rosgraph_msgs/msg/Clock")
    # an unset hash falls back to the installed type description's
    assert topics["/unset"].type_hash == md.type_hash("rosgraph_msgs/msg/Clock")


def test_empty_bag_opens_everywhere(tmp_path):
    folder = tmp_path / "empty"
    with bag.BagWriter(folder) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert bag.bag_topics(folder) == {"/clock": ("rosgraph_msgs/msg/Clock", 0)}
    assert list(bag.read_bag(folder)) == []
    with AnyReader([folder]) as reader:
        assert reader.message_count == 0 and [c.topic for c in reader.connections] == ["/clock"]


# ------------------------------------------------------------ bad input

def test_bad_input_is_refused_with_the_value_named(tmp_path):
    folder = tmp_path / "b"
    writer = bag.BagWriter(folder)
    with pytest.raises(bag.BagError, match="'/nope'.*not added"):
        writer.write("/nope", b"\x00\x01\x00\x00", T0)
    with pytest.raises(bag.BagError, match="'no_slash'"):
        writer.add_topic("no_slash", "rosgraph_msgs/msg/Clock")
    with pytest.raises(bag.BagError, match="'Clock'"):
        writer.add_topic("/c", "Clock")
    with pytest.raises(bag.BagError, match="nonexistent_msgs/msg/Nope"):
        writer.add_topic("/c", "nonexistent_msgs/msg/Nope")
    with pytest.raises(bag.BagError, match="'RIHS01_xyz'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "", "RIHS01_xyz")
    with pytest.raises(bag.BagError, match="offered_qos_profiles of '/c'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "- history: sometimes\n")
    with pytest.raises(bag.BagError, match="offered_qos_profiles of '/c'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "[unclosed")
    writer.add_topic("/c", "rosgraph_msgs/msg/Clock")
    writer.add_topic("/c", "rosgraph_msgs/Clock")           # same type again: no-op
    with pytest.raises(bag.BagError, match="'/c' was added as rosgraph_msgs/msg/Clock"):
        writer.add_topic("/c", "std_msgs/msg/Header")
    with pytest.raises(bag.BagError, match="CDR bytes"):
        writer.write("/c", "text", T0)
    with pytest.raises(bag.BagError, match="log_time_ns 1.5"):
        writer.write("/c", b"\x00\x01\x00\x00", 1.5)
    with pytest.raises(bag.BagError, match="log_time_ns -1"):
        writer.write("/c", b"\x00\x01\x00\x00", -1)
    writer.write("/c", serialize_message(Clock()), np.int64(T0))   # numpy ints are fine
    writer.close()
    writer.close()                                          # idempotent
    with pytest.raises(bag.BagClosedError, match="closed"):
        writer.write("/c", serialize_message(Clock()), T0)
    assert bag.bag_topics(folder) == {"/c": ("rosgraph_msgs/msg/Clock", 1)}

    with pytest.raises(bag.BagError, match=f"{folder}.*not empty"):
        bag.BagWriter(folder)
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(bag.BagError, match="notes.txt"):
        bag.BagWriter(folder, overwrite=True)
    (folder / "notes.txt").unlink()
    with bag.BagWriter(folder, overwrite=True) as again:
        again.add_topic("/c", "rosgraph_msgs/msg/Clock")
    assert bag.bag_topics(folder) == {"/c": ("rosgraph_msgs/msg/Clock", 0)}
    for kwargs, word in (({"chunk_size": 0}, "chunk_size"), ({"compression": "gz"}, "'gz'"),
                         ({"flush_interval_s": 0}, "flush_interval_s")):
        with pytest.raises(bag.BagError, match=word):
            bag.BagWriter(tmp_path / "x", **kwargs)


def test_reader_refuses_what_is_not_a_bag(tmp_path):
    with pytest.raises(bag.BagError, match="does not exist"):
        list(bag.read_bag(tmp_path / "missing"))
    (tmp_path / "empty_folder").mkdir()
    with pytest.raises(bag.BagError, match="no .mcap"):
        bag.bag_topics(tmp_path / "empty_folder")
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(bag.BagError, match="not an MCAP file"):
        list(bag.read_bag(tmp_path / "x.mcap"))


# ------------------------------------------------------------ crashes

def chunk_ends(mcap_path):
    """[(end offset of each chunk record, last log time in it)]."""
    with open(mcap_path, "rb") as handle:
        summary = make_reader(handle).get_summary()
    return [(ci.chunk_start_offset + ci.chunk_length, ci.message_end_time)
            for ci in summary.chunk_indexes]


def test_truncated_file_yields_the_messages_of_its_complete_chunks(complete_bag, plan,
                                                                  tmp_path):
    source = complete_bag / "run1_0.mcap"
    data = source.read_bytes()
    ends = chunk_ends(source)
    assert len(ends) >= 4
    logs = [log for _, _, log, _ in plan]
    cuts = [0, 5, 30, ends[0][0] - 1, ends[0][0], ends[0][0] + 3, ends[1][0] + 17,
            ends[-1][0] - 3,
            len(data) - 40, len(data) - 1]
    for cut in cuts:
        folder = tmp_path / f"cut{cut}"
        folder.mkdir()
        (folder / "cut_0.mcap").write_bytes(data[:cut])
        complete = [end_time for end, end_time in ends if end <= cut]
        last = complete[-1] if complete else None
        expected = [p for p in plan if last is not None and p[2] <= last]
        got = list(bag.read_bag(folder))
        assert [m.log_time_ns for m in got] == [p[2] for p in expected], cut
        for (topic, msg, *_), m in zip(expected, got):
            assert m.topic == topic and m.data == cdr(msg)
        if cut >= ends[0][0]:
            assert 0 < len(got) <= len(logs)
        info = bag.bag_info(folder)
        assert info.complete is False and info.message_count == len(expected)


def test_repair_makes_a_truncated_bag_readable_by_every_tool(complete_bag, plan, tmp_path):
    data = (complete_bag / "run1_0.mcap").read_bytes()
    ends = chunk_ends(complete_bag / "run1_0.mcap")
    cut, last = ends[2][0] + 100, ends[2][1]
    folder = tmp_path / "dead"
    folder.mkdir()
    (folder / "dead_0.mcap").write_bytes(data[:cut])
    expected = [p for p in plan if p[2] <= last]
    with pytest.raises(Exception):
        with AnyReader([folder / "dead_0.mcap"]):      # no footer: rosbags gives up
            pass
    info = bag.repair_bag(folder)
    assert info.complete and info.message_count == len(expected) and info.lost_bytes > 0
    assert (folder / "dead_0.mcap.broken").read_bytes() == data[:cut]
    meta = bag.read_metadata(folder)
    assert meta["message_count"] == len(expected)
    assert meta["relative_file_paths"] == ["dead_0.mcap"]
    assert {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
            for t in meta["topics_with_message_count"]} == TOPICS
    with AnyReader([folder]) as reader:
        got = [(c.topic, ts, reader.deserialize(raw, c.msgtype))
               for c, ts, raw in reader.messages()]
    assert [(t, ts) for t, ts, _ in got] == [(p[0], p[2]) for p in expected]
    for (topic, msg, *_), (_, _, decoded) in zip(expected, got):
        assert_same(msg, decoded, topic)
    ours = list(bag.read_bag(folder))
    assert [(m.log_time_ns, m.publish_time_ns, m.sequence) for m in ours] == [
        (p[2], p[3], s) for p, s in zip(expected, sequences(expected))]
    # a second repair of a complete bag changes nothing but metadata.yaml
    again = bag.repair_bag(folder)
    assert again.message_count == len(expected) and again.lost_bytes == 0


def sequences(entries):
    seen = {}
    out = []
    for topic, *_ in entries:
        seen[topic] = seen.get(topic, 0) + 1
        out.append(seen[topic])
    return out


def test_chunks_reach_the_disk_while_the_writer_is_open(tmp_path, plan):
    folder = tmp_path / "live"
    writer = bag.BagWriter(folder, chunk_size=2048, flush_interval_s=None)
    for topic, msgtype in TOPICS.items():
        writer.add_topic(topic, msgtype)
    for topic, msg, log, pub in plan[:40]:
        writer.write(topic, cdr(msg), log, pub)
    on_disk = list(bag.read_bag(folder))
    assert 0 < len(on_disk) < 40                 # finished chunks only, no buffering
    assert [m.log_time_ns for m in on_disk] == [p[2] for p in plan[:len(on_disk)]]
    writer.flush()
    assert len(list(bag.read_bag(folder))) == 40
    writer.close()
    timed = bag.BagWriter(tmp_path / "timed", flush_interval_s=0.05)
    timed.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    timed.write("/clock", serialize_message(Clock()), T0)
    time.sleep(0.06)
    timed.write("/clock", serialize_message(Clock()), T0 + 1)   # interval passed: chunk out
    assert len(list(bag.read_bag(tmp_path / "timed"))) == 2
    timed.close()


def test_close_from_a_handler_interrupting_write_is_deferred(tmp_path):
    folder = tmp_path / "deferred"
    writer = bag.BagWriter(folder)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    real = writer._file.message
    calls = []

    def interrupted(*args):
        writer.close()                 # what a signal handler would do mid-write
        calls.append(writer.closed)
        real(*args)

    writer._file.message = interrupted
    writer.write("/clock", serialize_message(Clock(clock=stamp(1))), T0)
    assert calls == [False] and writer.closed
    assert bag.bag_info(folder).complete
    with AnyReader([folder]) as reader:
        assert reader.message_count == 1


def test_install_signal_close_closes_and_chains(tmp_path):
    folder = tmp_path / "sig"
    writer = bag.BagWriter(folder)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", serialize_message(Clock()), T0)
    seen = []
    old = signal.signal(signal.SIGUSR1, lambda signum, frame: seen.append(writer.closed))
    try:
        restore = bag.install_signal_close(writer, signals=(signal.SIGUSR1,))
        os.kill(os.getpid(), signal.SIGUSR1)
        deadline = time.monotonic() + 5
        while not seen and time.monotonic() < deadline:
            time.sleep(0.01)
        assert seen == [True]
        restore()
        assert signal.getsignal(signal.SIGUSR1) is not None
        assert bag.read_metadata(folder)["message_count"] == 1
    finally:
        signal.signal(signal.SIGUSR1, old)


CHILD = textwrap.dedent("""
    import pickle, sys, time, signal
    sys.path.insert(0, {repo!r})
    from meteorot_ros.bags import bag
    folder, mode, payload = sys.argv[1], sys.argv[2], sys.argv[3]
    items = pickle.load(open(payload, "rb"))
    writer = bag.BagWriter(folder, chunk_size=2048, flush_interval_s=None)
    for topic, msgtype in {topics!r}.items():
        writer.add_topic(topic, msgtype)
    if mode == "kill":
        for topic, data, log, pub in items[:-3]:
            writer.write(topic, data, log, pub)
        writer.flush()                      # everything so far is on disk ...
        for topic, data, log, pub in items[-3:]:
            writer.write(topic, data, log, pub)   # ... these three are not
        print("ready", flush=True)
        time.sleep(60)
    elif mode == "kill-auto":
        for topic, data, log, pub in items:
            writer.write(topic, data, log, pub)   # no flush: only finished chunks
        print("ready", flush=True)
        time.sleep(60)
    else:
        # the dispositions a terminal gives; a shell starting the test run in
        # the background (no job control) hands the child SIGINT ignored
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        bag.install_signal_close(writer)
        k = 0
        while True:                          # write until the signal arrives
            topic, data, log, pub = items[k % len(items)]
            writer.write(topic, data, {t0!r} + k, {t0!r} + k)
            k += 1
            if k == 50:
                print("ready", flush=True)
""")


def run_child(tmp_path, mode, plan):
    payload = tmp_path / "payload.pkl"
    items = [(topic, cdr(msg), log, pub) for topic, msg, log, pub in plan]
    payload.write_bytes(pickle.dumps(items))
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(repo=str(REPO), topics=TOPICS, t0=T0))
    folder = tmp_path / f"child_{mode}"
    proc = subprocess.Popen([sys.executable, str(script), str(folder), mode, str(payload)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        raise AssertionError(f"child failed: {line!r} {proc.stderr.read()}")
    return proc, folder, items


@pytest.mark.parametrize("mode", ["kill", "kill-auto"])
def test_sigkilled_recorder_leaves_its_finished_chunks(tmp_path, plan, mode):
    proc, folder, items = run_child(tmp_path, mode, plan)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert not (folder / "metadata.yaml").exists()
    got = list(bag.read_bag(folder))
    if mode == "kill":      # flushed explicitly: all but the last three survive
        n = len(items) - 3
    else:                   # the chunks the writer finished on its own survive
        n = len(got)
        assert len(items) // 4 < n < len(items)
    assert [(m.topic, m.data, m.log_time_ns) for m in got] == [
        (t, d, log) for t, d, log, _ in items[:n]]
    info = bag.repair_bag(folder, keep_original=False)
    assert info.message_count == n
    assert not list(folder.glob("*.broken")) and not list(folder.glob("*.repairing"))
    with AnyReader([folder]) as reader:
        assert reader.message_count == n
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_sigterm_leave_a_complete_bag(tmp_path, plan, signum):
    proc, folder, _ = run_child(tmp_path, "signal", plan)
    time.sleep(0.2)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=20)
    if signum == signal.SIGTERM:
        assert proc.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM), err
    else:
        assert "KeyboardInterrupt" in err, err
    info = bag.bag_info(folder)
    assert info.complete and info.message_count >= 50
    meta = bag.read_metadata(folder)
    assert meta["message_count"] == info.message_count
    with AnyReader([folder]) as reader:
        assert reader.message_count == info.message_count
        n = sum(1 for conn, _, raw in reader.messages()
                if reader.deserialize(raw, conn.msgtype) is not None)
    assert n == info.message_count


def test_request_close_runs_the_follow_up_after_the_interrupted_write(tmp_path):
    writer = bag.BagWriter(tmp_path / "then")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    real = writer._file.message
    order = []

    def interrupted(*args):
        assert writer.request_close(then=lambda: order.append(("then", writer.closed))) is False
        real(*args)
        order.append(("written", writer.closed))

    writer._file.message = interrupted
    writer.write("/clock", cdr(Clock()), T0)
    assert order == [("written", False), ("then", True)]
    assert writer.request_close() is True                 # already closed: no-op
    assert bag.read_metadata(tmp_path / "then")["message_count"] == 1


def test_bag_modules_never_import_rclpy():
    code = textwrap.dedent("""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name == "rclpy" or name.startswith("rclpy."):
                    raise ImportError("rclpy is blocked")
        sys.meta_path.insert(0, Block())
        sys.path.insert(0, %r)
        from meteorot_ros.bags import bag
        from meteorot_ros.bags import message_definitions
        import tempfile, os
        folder = os.path.join(tempfile.mkdtemp(), "b")
        with bag.BagWriter(folder) as w:
            w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            w.write("/clock", b"\\x00\\x01\\x00\\x00" + bytes(8), 1)
        assert bag.bag_topics(folder) == {"/clock": ("rosgraph_msgs/msg/Clock", 1)}
        assert not [m for m in sys.modules if m.split(".")[0] == "rclpy"]
        print("ok")
    """) % str(REPO)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.stdout.strip() == "ok", out.stderr


def test_a_second_signal_during_close_waits_for_the_close(tmp_path):
    writer = bag.BagWriter(tmp_path / "twice")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", cdr(Clock()), T0)
    real = writer._file.finish
    order = []

    def finish(*args):
        # a second signal arrives while the footer is being written
        assert writer.request_close(then=lambda: order.append(bag.bag_info(
            tmp_path / "twice").complete)) is False
        real(*args)

    writer._file.finish = finish
    writer.close()
    assert order == [True]
