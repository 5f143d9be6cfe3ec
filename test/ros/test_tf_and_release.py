"""TF, the sim-time epoch, marker deletion and release directions (issue 13,
items 1, 6, 7), on the session's real run: `meteorot run` with the simulator
and the statistics node as separate processes over real DDS (fixture
`pipeline_run`), read back from its bag with our reader and with two
independent ones (rosbags, mcap-ros2-support).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from ros_helpers import TEST_COUNT
from meteorot_ros.bags.reader import bag_info, read_bag
from meteorot_ros.bags.transforms import decode_tf_message
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros.sim_time import SIM_EPOCH_NS

TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def decoded(bag, topic):
    from rclpy.serialization import deserialize_message
    return [deserialize_message(r.data, conv.TOPIC_TYPES[topic])
            for r in read_bag(bag, topics=[topic])]


def final_states(bag):
    return {s.meteoroid_id: (s, m) for m in decoded(bag, conv.TOPIC_FINAL_STATE)
            if not conv.is_population_complete(m) for s in [conv.final_state_from_msg(m)]}


@pytest.fixture(scope="module")
def reflown(pipeline_run):
    """Each meteoroid of the run flown again here, from the run's own
    parameters (params.yaml): {id: MemberResult} with its trajectory samples."""
    from meteorot_ros.ros import parameters
    from meteorot_ros.ros.simulator_node import integrate_member
    out, _ = pipeline_run
    files = yaml.safe_load((out / "params.yaml").read_text())
    section = next(v for k, v in files.items() if k.endswith("simulator"))
    params = {**parameters.defaults("simulator"), **section["ros__parameters"]}
    return {r.state.meteoroid_id: r for r in
            (integrate_member(params, i) for i in range(TEST_COUNT))}


def test_tf_is_in_the_bag_and_equals_the_odometry_poses(pipeline_run):
    out, _ = pipeline_run
    bag = out / "bag"
    info = bag_info(bag)
    for topic in (conv.TOPIC_TF, conv.TOPIC_TF_STATIC):
        assert info.topics[topic].msgtype == "tf2_msgs/msg/TFMessage"
        assert info.topics[topic].type_hash == TFMESSAGE_HASH
    static_qos = yaml.safe_load(info.topics[conv.TOPIC_TF_STATIC].offered_qos_profiles)
    assert static_qos[0]["durability"] == "transient_local" and static_qos[0]["depth"] == 1
    odometry = decoded(bag, conv.TOPIC_ODOMETRY)
    tf = [decode_tf_message(r.data) for r in read_bag(bag, topics=[conv.TOPIC_TF])]
    assert len(tf) == len(odometry) == info.topics[conv.TOPIC_TF].message_count
    for transforms, odom in zip(tf, odometry):
        (t,) = transforms
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        assert t.stamp_ns == conv.stamp_to_ns(odom.header.stamp)
        assert (t.parent, t.child) == ("comet", odom.child_frame_id)
        assert t.child == conv.meteoroid_frame(conv.meteoroid_id_of(odom))
        assert t.translation == (p.x, p.y, p.z) and t.rotation == (q.x, q.y, q.z, q.w)
    (static,) = [decode_tf_message(r.data) for r in read_bag(bag, topics=[
        conv.TOPIC_TF_STATIC])]
    assert static == [conv.static_transform("world", SIM_EPOCH_NS)]


def test_independent_readers_decode_tf_as_the_odometry(pipeline_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out, _ = pipeline_run
    bag = out / "bag"
    poses = [(conv.stamp_to_ns(o.header.stamp), o.child_frame_id, o.pose.pose.position.x,
              o.pose.pose.position.y, o.pose.pose.position.z, o.pose.pose.orientation.w)
             for o in decoded(bag, conv.TOPIC_ODOMETRY)]

    def row(ts):
        tr, r = ts.transform.translation, ts.transform.rotation
        return (ts.header.stamp.sec * 10**9 + ts.header.stamp.nanosec, ts.child_frame_id,
                tr.x, tr.y, tr.z, r.w)

    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in ("/tf", "/tf_static")]
        by_rosbags = {"/tf": [], "/tf_static": []}
        for c, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, c.msgtype)
            by_rosbags[c.topic] += [(ts.header.frame_id, row(ts)) for ts in msg.transforms]
    assert [r for _, r in by_rosbags["/tf"]] == poses
    assert {f for f, _ in by_rosbags["/tf"]} == {"comet"}
    assert by_rosbags["/tf_static"] == [("world", (SIM_EPOCH_NS, "comet", 0.0, 0.0, 0.0, 1.0))]
    by_mcap = []
    for file in bag_info(bag).files:
        with open(file, "rb") as f:
            for schema, channel, _, msg in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                        topics=["/tf"]):
                assert schema.name == "tf2_msgs/msg/TFMessage"
                by_mcap += [row(ts) for ts in msg.transforms]
    assert by_mcap == poses


def test_stamps_start_at_the_epoch_and_are_epoch_plus_t(pipeline_run, reflown):
    out, _ = pipeline_run
    bag = out / "bag"
    clock = [conv.stamp_to_ns(m.clock) for m in decoded(bag, conv.TOPIC_CLOCK)]
    assert clock[0] == SIM_EPOCH_NS > 0
    for topic in (conv.TOPIC_ODOMETRY, conv.TOPIC_WRENCH, conv.TOPIC_INERTIA):
        assert min(conv.stamp_to_ns(m.header.stamp) for m in decoded(bag, topic)) == \
            SIM_EPOCH_NS, topic
    assert min(conv.stamp_to_ns(m.header.stamp) for a in decoded(bag, conv.TOPIC_MARKER)
               for m in a.markers) == SIM_EPOCH_NS
    odometry = decoded(bag, conv.TOPIC_ODOMETRY)
    offset = SIM_EPOCH_NS * 1e-9
    for mid in sorted(reflown):
        stamps = [conv.stamp_to_ns(o.header.stamp) for o in odometry
                  if conv.meteoroid_id_of(o) == mid]
        assert stamps == [conv.stamp_to_ns(conv.stamp_from_seconds(offset + s.t))
                          for s in reflown[mid].samples]
        offset += reflown[mid].state.flight_time
    states = final_states(bag)
    assert conv.stamp_to_ns(states[max(states)][1].header.stamp) == \
        conv.stamp_to_ns(conv.stamp_from_seconds(offset))


def test_each_meteoroids_last_marker_is_a_delete_at_its_end(pipeline_run):
    out, _ = pipeline_run
    bag = out / "bag"
    markers = [m for a in decoded(bag, conv.TOPIC_MARKER) for m in a.markers
               if m.ns == "meteoroid"]
    states = final_states(bag)
    assert {m.id for m in markers} == set(states)
    for mid, (_, final) in states.items():
        own = [m for m in markers if m.id == mid]
        assert own[-1].action == conv.Marker.DELETE and own[-1].ns == "meteoroid"
        assert [m.action for m in own[:-1]] == [conv.Marker.ADD] * (len(own) - 1)
        assert own[-1].header.stamp == final.header.stamp
        assert own[-1].header.frame_id == conv.meteoroid_frame(mid)


def test_release_directions_turn_the_published_flight(pipeline_run, reflown):
    """Rotating the published pose back reproduces the integrated flight: the
    position and attitude to rounding (a rotation by a general angle cannot
    be exact in floating point: only signed axis permutations map every
    double vector onto doubles; each way of `spin.rotate` rounds a few
    times), within 8 ulp of |r| and of |q| = 1 (measured: 2 ulp on this run,
    at most 7 ulp of |r| and 2 of |q| over 20,000 random turns); the twist
    and the wrench, body-frame quantities that a release direction does not
    turn, bit for bit; the final state as flown, bit for bit (wall time
    aside), with its release direction."""
    out, _ = pipeline_run
    bag = out / "bag"
    states = final_states(bag)
    odometry = decoded(bag, conv.TOPIC_ODOMETRY)
    wrenches = decoded(bag, conv.TOPIC_WRENCH)
    directions = []
    worst = 0.0
    for mid, result in sorted(reflown.items()):
        state = states[mid][0]
        mine = {k: v for k, v in state.as_row().items() if k != "wall_time"}
        again = {k: v for k, v in result.state.as_row().items() if k != "wall_time"}
        assert mine == again
        d = np.array(state.release_direction)
        assert d[0] > 0.0 and abs(np.linalg.norm(d) - 1.0) < 1e-15
        directions.append(d)
        release = conv.release_quaternion(state)
        odom = [o for o in odometry if conv.meteoroid_id_of(o) == mid]
        wrench = [w for w in wrenches if conv.meteoroid_id_of(w) == mid]
        assert len(odom) == len(wrench) == len(result.samples) > 10
        for o, w, sample in zip(odom, wrench, result.samples):
            p, q = o.pose.pose.position, o.pose.pose.orientation
            position, attitude = conv.flight_pose((p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                                                  release)
            ulp_r = np.spacing(np.linalg.norm(sample.position))
            worst = max(worst, float(np.max(np.abs(position - sample.position))) / ulp_r,
                        float(np.max(np.abs(attitude - sample.attitude))) / np.spacing(1.0))
            flat = conv.sample_to_odometry(sample, mid)           # unturned, as integrated
            assert o.twist.twist == flat.twist.twist
            assert w.wrench == conv.sample_to_wrench(sample, mid).wrench
        # the published radial line starts on the surface along d
        p0 = odom[0].pose.pose.position
        np.testing.assert_allclose(np.array([p0.x, p0.y, p0.z]) / np.linalg.norm(
            [p0.x, p0.y, p0.z]), d, atol=1e-12)
    print(f"rotating back: at most {worst:.2f} ulp off the integrated flight")
    assert worst <= 8.0, worst
    # a coma: every meteoroid leaves in its own direction
    assert min(np.degrees(np.arccos(np.clip(a @ b, -1, 1)))
               for k, a in enumerate(directions) for b in directions[k + 1:]) > 1.0
