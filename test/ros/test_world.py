"""The meteoroids in the host's world: the comet where the host says it is
(comet_state_source topic), the host's frames, a spacecraft's view.

A stand-in host (scenario_world.py) publishes its comet's heliocentric state
and its spacecraft's pose; the simulator and the recorder are real processes
over DDS. Every verdict reads the bag with rosbags (an independent reader)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from ros_helpers import HERE, run_isolated

AU = 1.495978707e11


@pytest.fixture(scope="module")
def world(tmp_path_factory, ros_env, rock_mesh):
    out = tmp_path_factory.mktemp("world")
    result = run_isolated([sys.executable, HERE / "scenario_world.py", out, rock_mesh],
                          ros_env, timeout=400)
    return out, json.loads(result.stdout.strip().splitlines()[-1])


def _bag(out):
    """{topic: [(log_time, message)]} of the bag, through rosbags."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    messages = {}
    with AnyReader([out / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for connection, log_time, raw in r.messages():
            messages.setdefault(connection.topic, []).append(
                (log_time, r.deserialize(raw, connection.msgtype)))
    return messages


def _final_states(messages) -> list:
    states = []
    for _, msg in messages["/meteorot/final_state"]:
        for status in msg.status:
            if status.name != "population_complete":
                states.append({kv.key: kv.value for kv in status.values})
    return states


def test_releases_wait_for_the_host_s_comet_state(world):
    out, report = world
    held = report["held"]
    assert held["comet_state"] == "none yet"
    assert int(held["released"]) == 0 and report["odometry_before_state"] == 0
    assert int(held["releases_held_for_comet_state"]) >= 1
    log = (out / "simulator.log").read_text()
    assert log.count("no comet state on /meteorot/comet_state yet") == 1, log
    assert report["exits"] == [0, 0]
    assert int(report["after"]["comet_states_received"]) > 0


def test_every_release_is_at_the_host_s_distance_on_its_lit_hemisphere(world):
    out, report = world
    states = _final_states(_bag(out))
    assert len(states) == 4
    sun = -np.array(report["comet_position"]) / np.linalg.norm(report["comet_position"])
    for state in states:
        assert float(state["release_r_au"]) == pytest.approx(0.5, rel=1e-9)
        direction = np.array([float(state[f"release_direction_{c}"]) for c in "xyz"])
        assert np.linalg.norm(direction) == pytest.approx(1.0, abs=1e-12)
        assert direction @ sun > 0.0, state           # lit from the host's Sun
    # not the orbit's Sun (+x of the comet frame): the host's is not along +x
    assert sun[0] < 0.9


def _compose(parent, child):
    """parent_T_child composed: (translation, quaternion xyzw) with our quaternion code."""
    from meteorot_ros.physics.spin import quaternion_multiply, rotate
    (t1, q1), (t2, q2) = parent, child
    return np.array(t1) + rotate(q1, t2), quaternion_multiply(q1, q2)


def test_a_meteoroid_seen_from_the_spacecraft_through_the_recorded_frames(world):
    """heliocentric -> comet (the bag's /tf from the recorded comet state),
    comet -> meteoroid_<id> (the bag's /tf), heliocentric -> spacecraft (the
    recorded host odometry) give the meteoroid in the spacecraft frame equal,
    to 1e-6 relative, to scipy's rotation of the odometry position offset by
    the host's own comet and spacecraft positions."""
    from scipy.spatial.transform import Rotation
    out, report = world
    messages = _bag(out)
    static = [t for _, m in messages.get("/tf_static", []) for t in m.transforms]
    assert all(t.child_frame_id != "comet" for t in static)    # only the host's comet frame
    comet_frames, meteoroid_frames = [], {}
    for _, msg in messages["/tf"]:
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            pose = ((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
            if (t.header.frame_id, t.child_frame_id) == ("heliocentric", "comet"):
                comet_frames.append(pose)
            else:
                assert t.header.frame_id == "comet", t.header.frame_id
                stamp = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
                meteoroid_frames[(t.child_frame_id, stamp)] = pose
    assert comet_frames
    assert np.allclose(comet_frames[-1][0], report["comet_position"], rtol=1e-12)
    (_, spacecraft), *_ = messages["/spacecraft/odometry"]
    p, q = spacecraft.pose.pose.position, spacecraft.pose.pose.orientation
    world_spacecraft = ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
    inverse = (-np.array(Rotation.from_quat(world_spacecraft[1]).inv().apply(
        world_spacecraft[0])), Rotation.from_quat(world_spacecraft[1]).inv().as_quat())
    odometry = [m for _, m in messages["/meteorot/odometry"]]
    assert len(odometry) == len(meteoroid_frames)
    checked = 0
    for msg in odometry[::7]:
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        pose = meteoroid_frames[(msg.child_frame_id, stamp)]
        via_tf = _compose(inverse, _compose(comet_frames[-1], pose))[0]
        m = msg.pose.pose.position
        independent = Rotation.from_quat(report["spacecraft"][1]).inv().apply(
            np.array(report["comet_position"]) + [m.x, m.y, m.z]
            - np.array(report["spacecraft"][0]))
        assert np.allclose(via_tf, independent, rtol=1e-6, atol=0.0), msg.child_frame_id
        checked += 1
    assert checked >= 4
