"""meteorot_ros.bags.writer: the bags BagWriter writes, checked with independent
readers (`rosbags` on folder and bare .mcap, `mcap_ros2.decoder`, mcap's
summary) and its refusals of bad input.
"""

import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from rosgraph_msgs.msg import Clock

from bag_samples import SEP, T0, TOPICS, assert_same, cdr
from meteorot_ros.bags import message_definitions as md
from meteorot_ros.bags.errors import BagClosedError, BagError
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.reader import bag_info, bag_topics, read_bag
from meteorot_ros.bags.writer import BagWriter


def test_layout_and_writer_counts(complete_bag, plan):
    assert sorted(p.name for p in complete_bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    counts = {}
    for topic, *_ in plan:
        counts[topic] = counts.get(topic, 0) + 1
    assert bag_topics(complete_bag) == {t: (TOPICS[t], counts[t]) for t in TOPICS}
    assert bag_topics(complete_bag / "run1_0.mcap") == bag_topics(complete_bag)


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


def test_type_hash_matches_the_installed_type_description(complete_bag):
    import json
    data = json.loads(md.find_msg_file("nav_msgs/msg/Odometry", suffix=".json").read_text())
    want = next(h["hash_string"] for h in data["type_hashes"]
                if h["type_name"] == "nav_msgs/msg/Odometry")
    assert bag_info(complete_bag).topics["/meteoroid/odom"].type_hash == want


def test_uninstalled_type_with_given_definition_and_empty_hash(tmp_path):
    folder = tmp_path / "custom"
    cdr = [b"\x00\x01\x00\x00" + np.array([x], "<f8").tobytes() for x in (1.5, -2.25)]
    with BagWriter(folder) as writer:
        writer.add_topic("/thing", "fake_msgs/msg/Thing", "", "",
                         message_definition="float64 x\n")
        for k, data in enumerate(cdr):
            writer.write("/thing", data, T0 + k)
    info = read_metadata(folder)
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    assert meta["type_description_hash"] == "" and meta["offered_qos_profiles"] == []
    with AnyReader([folder]) as reader:
        values = [reader.deserialize(raw, c.msgtype).x for c, _, raw in reader.messages()]
    assert values == [1.5, -2.25]
    assert [m.publish_time_ns for m in read_bag(folder)] == [T0, T0 + 1]


def test_rclpy_type_hash_object_is_accepted(tmp_path):
    from rclpy.type_hash import TypeHash
    value = bytes.fromhex(md.type_hash("rosgraph_msgs/msg/Clock")[7:])
    with BagWriter(tmp_path / "h") as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", "", TypeHash(1, value))
        writer.add_topic("/unset", "rosgraph_msgs/msg/Clock", "", TypeHash())
    topics = bag_info(tmp_path / "h").topics
    assert topics["/clock"].type_hash == md.type_hash("rosgraph_msgs/msg/Clock")
    # an unset hash falls back to the installed type description's
    assert topics["/unset"].type_hash == md.type_hash("rosgraph_msgs/msg/Clock")


def test_empty_bag_opens_everywhere(tmp_path):
    folder = tmp_path / "empty"
    with BagWriter(folder) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert bag_topics(folder) == {"/clock": ("rosgraph_msgs/msg/Clock", 0)}
    assert list(read_bag(folder)) == []
    with AnyReader([folder]) as reader:
        assert reader.message_count == 0 and [c.topic for c in reader.connections] == ["/clock"]


def test_bad_input_is_refused_with_the_value_named(tmp_path):
    folder = tmp_path / "b"
    writer = BagWriter(folder)
    with pytest.raises(BagError, match="'/nope'.*not added"):
        writer.write("/nope", b"\x00\x01\x00\x00", T0)
    with pytest.raises(BagError, match="'no_slash'"):
        writer.add_topic("no_slash", "rosgraph_msgs/msg/Clock")
    with pytest.raises(BagError, match="'Clock'"):
        writer.add_topic("/c", "Clock")
    with pytest.raises(BagError, match="nonexistent_msgs/msg/Nope"):
        writer.add_topic("/c", "nonexistent_msgs/msg/Nope")
    with pytest.raises(BagError, match="'RIHS01_xyz'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "", "RIHS01_xyz")
    with pytest.raises(BagError, match="offered_qos_profiles of '/c'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "- history: sometimes\n")
    with pytest.raises(BagError, match="offered_qos_profiles of '/c'"):
        writer.add_topic("/c", "rosgraph_msgs/msg/Clock", "[unclosed")
    writer.add_topic("/c", "rosgraph_msgs/msg/Clock")
    writer.add_topic("/c", "rosgraph_msgs/Clock")           # same type again: no-op
    with pytest.raises(BagError, match="'/c' was added as rosgraph_msgs/msg/Clock"):
        writer.add_topic("/c", "std_msgs/msg/Header")
    with pytest.raises(BagError, match="CDR bytes"):
        writer.write("/c", "text", T0)
    with pytest.raises(BagError, match="log_time_ns 1.5"):
        writer.write("/c", b"\x00\x01\x00\x00", 1.5)
    with pytest.raises(BagError, match="log_time_ns -1"):
        writer.write("/c", b"\x00\x01\x00\x00", -1)
    writer.write("/c", serialize_message(Clock()), np.int64(T0))   # numpy ints are fine
    writer.close()
    writer.close()                                          # idempotent
    with pytest.raises(BagClosedError, match="closed"):
        writer.write("/c", serialize_message(Clock()), T0)
    assert bag_topics(folder) == {"/c": ("rosgraph_msgs/msg/Clock", 1)}

    with pytest.raises(BagError, match=f"{folder}.*not empty"):
        BagWriter(folder)
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(BagError, match="notes.txt"):
        BagWriter(folder, overwrite=True)
    (folder / "notes.txt").unlink()
    with BagWriter(folder, overwrite=True) as again:
        again.add_topic("/c", "rosgraph_msgs/msg/Clock")
    assert bag_topics(folder) == {"/c": ("rosgraph_msgs/msg/Clock", 0)}
    for kwargs, word in (({"chunk_size": 0}, "chunk_size"), ({"compression": "gz"}, "'gz'"),
                         ({"flush_interval_s": 0}, "flush_interval_s")):
        with pytest.raises(BagError, match=word):
            BagWriter(tmp_path / "x", **kwargs)


def test_chunks_reach_the_disk_while_the_writer_is_open(tmp_path, plan):
    folder = tmp_path / "live"
    writer = BagWriter(folder, chunk_size=2048, flush_interval_s=None)
    for topic, msgtype in TOPICS.items():
        writer.add_topic(topic, msgtype)
    for topic, msg, log, pub in plan[:40]:
        writer.write(topic, cdr(msg), log, pub)
    on_disk = list(read_bag(folder, allow_incomplete=True))   # still being written
    assert 0 < len(on_disk) < 40                 # finished chunks only, no buffering
    assert [m.log_time_ns for m in on_disk] == [p[2] for p in plan[:len(on_disk)]]
    writer.flush()
    assert len(list(read_bag(folder, allow_incomplete=True))) == 40
    writer.close()
    timed = BagWriter(tmp_path / "timed", flush_interval_s=0.05)
    timed.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    timed.write("/clock", serialize_message(Clock()), T0)
    time.sleep(0.06)
    timed.write("/clock", serialize_message(Clock()), T0 + 1)   # interval passed: chunk out
    assert len(list(read_bag(tmp_path / "timed", allow_incomplete=True))) == 2
    timed.close()
