"""Core objects <-> messages (no DDS: serialisation only)."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from meteorot_ros.physics.final_state import FinalState
from meteorot_ros.ros import conversions as conv


def _state(**changes) -> FinalState:
    values = {}
    for i, field in enumerate(dataclasses.fields(FinalState)):
        if field.type == "int":
            values[field.name] = 3 + i
        elif field.type == "float":
            values[field.name] = (i + 1) / 7.0 * 10 ** (i % 9 - 4)
        elif field.type == "bool":
            values[field.name] = False
        else:
            values[field.name] = f"text_{i}"
    values.update(outcome="ejected", meteoroid_id=42, rotation_mode="SAM")
    values.update(changes)
    return FinalState(**values)


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_final_state_round_trips_bit_for_bit():
    state = _state(spin_frequency=math.nan, tumbling_angle=-0.0, energy_ratio=5e-324,
                   tensile_stress=1.7976931348623157e308, shadowing=False)
    msg = conv.final_state_to_msg(state, 1234.5)
    back = conv.final_state_from_msg(deserialize_message(serialize_message(msg),
                                                         conv.DiagnosticArray))
    for field in dataclasses.fields(FinalState):
        a, b = getattr(state, field.name), getattr(back, field.name)
        if isinstance(a, float):
            assert _bits(a) == _bits(b), field.name
        else:
            assert a == b and type(a) is type(b), field.name
    status = msg.status[0]
    assert status.name == status.hardware_id == "meteoroid_42"
    assert status.message == "ejected" and status.level == status.OK
    assert conv.stamp_to_seconds(msg.header.stamp) == pytest.approx(1234.5)
    assert conv.meteoroid_id_of(msg) == 42
    assert conv.final_state_to_msg(_state(outcome="fell_back"), 0).status[0].level == status.WARN


def test_final_state_message_refuses_missing_fields():
    msg = conv.final_state_to_msg(_state(), 0.0)
    del msg.status[0].values[5]
    with pytest.raises(ValueError, match="missing fields"):
        conv.final_state_from_msg(msg)
    with pytest.raises(ValueError):
        conv.final_state_from_msg(conv.summary_to_msg({}, 0.0, complete=True))


def test_population_complete_round_trip():
    done = conv.PopulationComplete(source="/shard_1/simulator", seed=9, first_index=10, count=5,
                                   published={"/meteorot/odometry": 77,
                                              "/meteorot/final_state": 6},
                                   end_time=3.25, first_id=10)
    msg = deserialize_message(serialize_message(conv.population_complete_msg(done)),
                              conv.DiagnosticArray)
    assert conv.is_population_complete(msg)
    assert conv.population_complete_from_msg(msg) == done
    assert list(done.meteoroid_ids) == [10, 11, 12, 13, 14]


class _Sample:
    t = 10.0
    position = np.array([4000.0, 5.0, -2.0])
    velocity = np.array([3.0, 0.5, -0.25])
    attitude = np.array([0.1, -0.2, 0.3, math.sqrt(1 - 0.14)])
    angular_velocity = np.array([0.5, -1.0, 2.0])
    force = np.array([1e-6, 2e-7, -3e-8])
    torque = np.array([1e-9, -2e-9, 3e-10])


def test_odometry_pose_in_comet_twist_in_body():
    odom = conv.sample_to_odometry(_Sample, 7, time_offset=100.0)
    assert odom.header.frame_id == "comet" and odom.child_frame_id == "meteoroid_7"
    assert conv.stamp_to_seconds(odom.header.stamp) == pytest.approx(110.0)
    p = odom.pose.pose.position
    assert (p.x, p.y, p.z) == tuple(_Sample.position)
    w = odom.twist.twist.angular
    assert (w.x, w.y, w.z) == tuple(_Sample.angular_velocity)
    # twist.linear is the velocity in the body frame: rotating it back gives v
    np.testing.assert_allclose(conv.odometry_velocity_comet(odom), _Sample.velocity,
                               rtol=1e-12, atol=1e-15)
    assert np.linalg.norm([odom.twist.twist.linear.x, odom.twist.twist.linear.y,
                           odom.twist.twist.linear.z]) == pytest.approx(
        np.linalg.norm(_Sample.velocity))
    assert conv.meteoroid_id_of(odom) == 7


def test_wrench_and_inertia_in_the_body_frame():
    wrench = conv.sample_to_wrench(_Sample, 7, 100.0)
    assert wrench.header.frame_id == "meteoroid_7"
    assert wrench.wrench.force.x == _Sample.force[0]
    assert wrench.wrench.torque.z == _Sample.torque[2]

    class Body:
        mass = 8.4e-4
        inertia = np.array([1e-9, 2e-9, 3e-9])
    inertia = conv.body_to_inertia(Body, 7, 100.0)
    assert inertia.header.frame_id == "meteoroid_7"
    assert inertia.inertia.m == Body.mass
    assert (inertia.inertia.ixx, inertia.inertia.iyy, inertia.inertia.izz) == (1e-9, 2e-9, 3e-9)
    assert inertia.inertia.ixy == inertia.inertia.ixz == inertia.inertia.iyz == 0.0


def test_summary_round_trip():
    summaries = {"M2002-050/diffuse/0.01": {"n_ejected": 4, "f_median": 0.1 + 0.2,
                                            "xi": math.nan, "gas_model": "M2002-050"}}
    msg = conv.summary_to_msg(summaries, 99.0, complete=True)
    back, complete = conv.summary_from_msg(deserialize_message(serialize_message(msg),
                                                               conv.DiagnosticArray))
    assert complete
    values = back["M2002-050/diffuse/0.01"]
    assert values["n_ejected"] == 4 and values["f_median"] == 0.1 + 0.2
    assert math.isnan(values["xi"]) and values["gas_model"] == "M2002-050"
    assert msg.status[0].name == "meteorot/M2002-050/diffuse/0.01"


def test_every_stream_uses_a_standard_type():
    standard = ("diagnostic_msgs", "nav_msgs", "geometry_msgs", "visualization_msgs",
                "rosgraph_msgs", "sensor_msgs")
    for topic, cls in conv.TOPIC_TYPES.items():
        assert conv.type_name(cls).split("/")[0] in standard, topic
        assert conv.message_class(conv.type_name(cls)) is cls


def test_dds_isolation_environment():
    from meteorot_ros.ros import dds
    with dds.claim_domain_id() as claim:
        assert 1 <= claim.domain_id <= 101
        with dds.claim_domain_id() as other:
            assert other.domain_id != claim.domain_id
        env = dds.isolated_env(claim.domain_id, base={"ROS_LOCALHOST_ONLY": "1"})
    assert env["ROS_DOMAIN_ID"] == str(claim.domain_id)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in env
    profile = open(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in profile
    assert "<address>127.0.0.1</address>" in profile and "<type>SHM</type>" in profile
    with pytest.raises(ValueError):
        dds.isolated_env(None, base={})


def test_ros_processes_see_only_loopback(ros_env):
    """Inside the tests' wrapper a process has only `lo` (when netns works)."""
    import sys
    from ros_helpers import run_isolated
    from meteorot_ros.ros import dds
    if not dds.netns_available():
        pytest.skip("no private network namespace here (loopback profile only)")
    result = run_isolated([sys.executable, "-c",
                           "import socket; print(sorted(n for _, n in socket.if_nameindex()))"],
                          ros_env, timeout=30)
    assert result.stdout.strip() == "['lo']"


def test_parameter_files_declare_only_known_parameters():
    """config/*.yaml are ROS 2 parameter files whose every key is a declared
    parameter of its node (a typo would otherwise be ignored silently)."""
    import yaml
    from ros_helpers import ROOT
    from meteorot_ros.ros import simulator_node, statistics_node
    declared = {"simulator": simulator_node.PARAMETERS, "statistics": statistics_node.PARAMETERS}
    for node, table in declared.items():
        data = yaml.safe_load((ROOT / "config" / f"{node}.yaml").read_text())
        (key, section), = data.items()
        assert key.split("/")[-1] == node
        params = section["ros__parameters"]
        assert set(params) == set(table), set(params) ^ set(table)
        for name, value in params.items():
            default = table[name][0]
            assert type(value) is type(default) or (
                isinstance(default, list) and isinstance(value, list)), name


def test_console_scripts_and_launch_file():
    import ast
    import importlib
    from ros_helpers import ROOT
    setup = (ROOT / "setup.py").read_text()
    for script, target in (("simulator", "meteorot_ros.ros.simulator_node:main"),
                           ("statistics", "meteorot_ros.ros.statistics_node:main")):
        assert f"{script} = {target}" in setup
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func))
    tree = ast.parse((ROOT / "launch" / "meteorot.launch.py").read_text())
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    # the executables are the console scripts, the node names of the shared run
    # plan (ros/shards.py); the launch file builds its nodes from `launch_plan`
    # (its arguments are tested in test_environment.py)
    import importlib.util
    spec = importlib.util.spec_from_file_location("meteorot_launch",
                                                  ROOT / "launch" / "meteorot.launch.py")
    launch = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch)
    arguments = {name: default for name, (default, _) in launch.argument_defaults().items()}
    plan = launch.launch_plan(dict(arguments, count="4", shards="2"), ROOT)
    assert [(n["package"], n["executable"]) for n in plan] == \
        [("meteorot_ros", "statistics"), ("meteorot_ros", "simulator"),
         ("meteorot_ros", "simulator")]
    from meteorot_ros.ros.shards import run_plan
    assert [n.name for n in run_plan(4, 2)] == ["statistics", "simulator", "simulator"]
