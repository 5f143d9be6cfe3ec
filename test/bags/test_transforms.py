"""tf2_msgs/msg/TFMessage written without tf2_msgs (bags.transforms).

Its RIHS01 hash, computed by message_definitions from the embedded .msg text
like every other type's, equals the one rosidl installs for Jazzy
(/opt/ros/jazzy/share/tf2_msgs/msg/TFMessage.json: RIHS01_e369d0f0...;
the same value rosbags computes from its own Jazzy type store); its CDR bytes
equal rosbags' serializer's, byte for byte, and two independent readers
decode a bag of them.
"""

from __future__ import annotations

import pytest

from meteorot_ros.bags import message_definitions as md
from meteorot_ros.bags.transforms import (TF_MESSAGE, TF_STATIC_QOS, Transform,
                                          decode_tf_message, encode_tf_message,
                                          odometry_tf_message)

ROSIDL_JAZZY_TFMESSAGE_HASH = (
    "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087")

TRANSFORMS = [
    Transform(1_000_000_000, "world", "comet", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
    Transform(1_234_567_891, "comet", "meteoroid_12", (3950.25, -1.5e-3, 7.0),
              (0.1, -0.2, 0.3, 0.9273618495495703)),
    Transform(98_765_432_100, "comet", "meteoroid_7", (1e5, 2e4, -3e4), (0.5, 0.5, 0.5, 0.5)),
]


def _rosbags_message(typestore, transforms):
    t = typestore.types
    return t[TF_MESSAGE](transforms=[t["geometry_msgs/msg/TransformStamped"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=x.stamp_ns // 10**9,
                                                   nanosec=x.stamp_ns % 10**9),
            frame_id=x.parent),
        child_frame_id=x.child,
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](*map(float, x.translation)),
            rotation=t["geometry_msgs/msg/Quaternion"](*map(float, x.rotation))))
        for x in transforms])


def test_type_hash_is_rosidls():
    from rosbags.typesys import Stores, get_typestore
    assert md.type_hash(TF_MESSAGE) == ROSIDL_JAZZY_TFMESSAGE_HASH
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01(TF_MESSAGE) == \
        ROSIDL_JAZZY_TFMESSAGE_HASH
    # the same algorithm on an installed type reproduces rosidl's installed hash
    td = md.type_description("geometry_msgs/msg/TransformStamped")
    assert md.compute_type_hash(td) == md.type_hash("geometry_msgs/msg/TransformStamped") == \
        "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206"


def test_schema_text_is_the_msg_and_its_dependencies():
    text = md.message_definition(TF_MESSAGE)
    assert text.startswith("geometry_msgs/TransformStamped[] transforms\n")
    for dep in ("geometry_msgs/TransformStamped", "std_msgs/Header",
                "builtin_interfaces/Time", "geometry_msgs/Transform",
                "geometry_msgs/Vector3", "geometry_msgs/Quaternion"):
        assert f"\nMSG: {dep}\n" in text, dep
    assert md.dependencies(TF_MESSAGE)[0] == "geometry_msgs/msg/TransformStamped"


@pytest.mark.parametrize("count", [0, 1, 2, 3])
def test_cdr_equals_rosbags_serializer_byte_for_byte(count):
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    ours = encode_tf_message(TRANSFORMS[:count])
    theirs = bytes(store.serialize_cdr(_rosbags_message(store, TRANSFORMS[:count]),
                                       TF_MESSAGE))
    assert ours == theirs
    assert decode_tf_message(ours) == TRANSFORMS[:count]
    back = store.deserialize_cdr(ours, TF_MESSAGE)
    assert [x.child_frame_id for x in back.transforms] == [t.child for t in TRANSFORMS[:count]]


def _rosbags_odometry(typestore, t: Transform):
    types = typestore.types
    msg = types["nav_msgs/msg/Odometry"]
    fields = {name: None for name in msg.__dataclass_fields__}
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](*map(float, t.translation)),
        orientation=types["geometry_msgs/msg/Quaternion"](*map(float, t.rotation)))
    covariance = __import__("numpy").arange(36, dtype=float)
    twist = types["geometry_msgs/msg/Twist"](
        linear=types["geometry_msgs/msg/Vector3"](1.0, 2.0, 3.0),
        angular=types["geometry_msgs/msg/Vector3"](4.0, 5.0, 6.0))
    fields.update(
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=t.stamp_ns // 10**9,
                                                       nanosec=t.stamp_ns % 10**9),
            frame_id=t.parent),
        child_frame_id=t.child,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                            covariance=covariance))
    return msg(**fields)


# frame names of every length mod 8, so that each padding before the pose occurs
ODOMETRY_POSES = [Transform(1_234_567_891 + k, "c" * (1 + k % 5), "meteoroid_" + "7" * k,
                            (3950.25 + k, -1.5e-3, 7.0), (0.1, -0.2, 0.3, 0.9273618495495703))
                  for k in range(9)]


@pytest.mark.parametrize("little_endian", [True, False])
def test_tf_from_odometry_bytes_equals_the_encoded_transform(little_endian):
    """The recorder's /tf from an Odometry's CDR (rosbags' serializer, either
    byte order) is the TFMessage of that Odometry's header and pose."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    for t in ODOMETRY_POSES:
        odometry = bytes(store.serialize_cdr(_rosbags_odometry(store, t),
                                             "nav_msgs/msg/Odometry",
                                             little_endian=little_endian))
        assert odometry[1] == int(little_endian)
        assert odometry_tf_message(odometry) == encode_tf_message([t]), t
        assert decode_tf_message(odometry_tf_message(odometry)) == [t]


def test_tf_from_odometry_bytes_refuses_what_is_no_odometry():
    with pytest.raises(ValueError, match="cannot be 4 bytes"):
        odometry_tf_message(b"\x00\x01\x00\x00")      # no header in it
    with pytest.raises(ValueError, match="cannot be 30 bytes"):
        odometry_tf_message(b"\x00\x01\x00\x00" + bytes(26))
    with pytest.raises(ValueError, match="encapsulation header 0003"):
        odometry_tf_message(b"\x00\x03\x00\x00" + bytes(100))      # PL_CDR_LE


def test_one_transform_stamped_equals_rclpys_bytes():
    """Inside a TFMessage one TransformStamped starts 4 bytes in (after the
    sequence length); its fields then follow rclpy's own serialization of a
    TransformStamped shifted by that length (same alignment mod 8)."""
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message
    t = TRANSFORMS[1]
    msg = TransformStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t.stamp_ns, 10**9)
    msg.header.frame_id, msg.child_frame_id = t.parent, t.child
    tr, q = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = t.translation
    q.x, q.y, q.z, q.w = t.rotation
    single = serialize_message(msg)
    ours = encode_tf_message([t])
    # strings: sec, nanosec, frame_id, child_frame_id up to the doubles are identical
    head = 4 + 4 + 4 + 4 + len(t.parent) + 1
    assert ours[8:8 + head] == single[4:4 + head]
    assert ours[-56:] == single[-56:]                   # the 7 doubles


def test_a_bag_of_tf_opens_in_rosbags_and_mcap_ros2(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from meteorot_ros.bags.qos import qos_profiles_yaml
    from meteorot_ros.bags.reader import bag_info
    from meteorot_ros.bags.writer import BagWriter
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/tf_static", TF_MESSAGE, qos_profiles_yaml([TF_STATIC_QOS]))
        writer.add_topic("/tf", TF_MESSAGE)
        writer.write("/tf_static", encode_tf_message(TRANSFORMS[:1]), 10, 10)
        for k, t in enumerate(TRANSFORMS[1:]):
            writer.write("/tf", encode_tf_message([t]), 20 + k, 20 + k)
    info = bag_info(tmp_path / "bag")
    assert info.topics["/tf"].type_hash == ROSIDL_JAZZY_TFMESSAGE_HASH
    assert "transient_local" in info.topics["/tf_static"].offered_qos_profiles
    with AnyReader([tmp_path / "bag"],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        got = [(c.topic, reader.deserialize(raw, c.msgtype).transforms[0].child_frame_id)
               for c, _, raw in reader.messages()]
    assert got == [("/tf_static", "comet"), ("/tf", "meteoroid_12"), ("/tf", "meteoroid_7")]
    with open(info.files[0], "rb") as f:
        decoded = [(ch.topic, m.transforms[0].transform.translation.x) for _, ch, _, m in
                   make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert decoded == [("/tf_static", 0.0), ("/tf", 3950.25), ("/tf", 1e5)]
