"""meteorot_ros.bags.metadata: the metadata.yaml a written bag gets."""

from bag_samples import TOPICS
from meteorot_ros.bags import message_definitions as md
from meteorot_ros.bags.metadata import read_metadata


def test_metadata_yaml_has_every_rosbag2_key(complete_bag, plan):
    info = read_metadata(complete_bag)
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
