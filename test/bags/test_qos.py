"""meteorot_ros.bags.qos: offered QoS profiles from rclpy objects and numeric
YAML, as rosbags reads them back."""

import yaml
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from rosgraph_msgs.msg import Clock

from bag_samples import T0
from meteorot_ros.bags.qos import qos_profiles_yaml
from meteorot_ros.bags.writer import BagWriter


def test_qos_from_rclpy_profiles_and_numeric_yaml(tmp_path):
    from rclpy.duration import Duration as RclDuration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    profile = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=RclDuration(seconds=2, nanoseconds=5))
    text = qos_profiles_yaml([profile])
    (d,) = yaml.safe_load(text)
    assert (d["history"], d["depth"], d["reliability"], d["durability"]) == (
        "keep_last", 7, "best_effort", "transient_local")
    assert d["deadline"] == {"sec": 2, "nsec": 5}
    numeric = yaml.safe_dump([{"history": 1, "depth": 3, "reliability": 2, "durability": 1,
                               "liveliness": 1}])
    with BagWriter(tmp_path / "q") as writer:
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
