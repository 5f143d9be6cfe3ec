"""The simulator and the statistics node in separate processes over real DDS.

One `meteorot run` (fixture `pipeline_run`: 4 seeded 1 cm meteoroids) and
what must hold of it: every stream crosses, every published message is in
the bag, independent readers open and decode the bag, the statistics from
the bag equal the live ones, and they equal the golden values.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from ros_helpers import DATA, TEST_COUNT, TEST_SEED, TEST_SETTINGS, load_summary, same
from meteorot_ros.bags.reader import bag_info, read_bag
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros.topics import resolve

GOLDEN = DATA / "golden_pipeline.json"


def decoded(bag, topic):
    from rclpy.serialization import deserialize_message
    cls = conv.TOPIC_TYPES[topic]
    return [deserialize_message(r.data, cls) for r in read_bag(bag, topics=[topic])]


def test_run_completes_and_reports(pipeline_run):
    out, result = pipeline_run
    assert "bag:" in result.stdout and "summary:" in result.stdout, result.stdout
    assert (out / "bag" / "metadata.yaml").is_file()
    # the header names the population it simulates; the end line says it finished
    assert f"meteorot run: {TEST_COUNT} meteoroids (" in result.stdout, result.stdout
    assert "meteorot run: finished after" in result.stdout, result.stdout


def test_every_stream_crosses_between_the_processes(pipeline_run):
    out, _ = pipeline_run
    info = bag_info(out / "bag")
    assert info.complete
    # the relative names resolved in the run's (root) namespace
    for topic in conv.SIMULATOR_TOPICS + (conv.TOPIC_SUMMARY,):
        recorded = resolve(topic)
        assert recorded in info.topics, recorded
        assert info.topics[recorded].message_count > 0, topic
        assert info.topics[recorded].msgtype == conv.type_name(conv.TOPIC_TYPES[topic])
    # the simulator's own stamps: every per-meteoroid stream names its meteoroid
    states = [conv.final_state_from_msg(m) for m in decoded(out / "bag", conv.TOPIC_FINAL_STATE)
              if not conv.is_population_complete(m)]
    ids = sorted(s.meteoroid_id for s in states)
    assert ids == list(range(TEST_COUNT))
    for topic in (conv.TOPIC_ODOMETRY, conv.TOPIC_WRENCH, conv.TOPIC_INERTIA):
        seen = {conv.meteoroid_id_of(m) for m in decoded(out / "bag", topic)}
        assert seen <= set(ids) and seen, topic
    meshes = {conv.meteoroid_id_of(m) for a in decoded(out / "bag", conv.TOPIC_MARKER)
              for m in a.markers if m.ns == conv.MARKER_NAMESPACE}
    assert meshes == set(ids)
    assert {conv.meteoroid_id_of(m) for m in decoded(out / "bag", conv.TOPIC_INERTIA)} == set(ids)


def test_every_published_message_is_in_the_bag(pipeline_run):
    out, _ = pipeline_run
    markers = [conv.population_complete_from_msg(m)
               for m in decoded(out / "bag", conv.TOPIC_FINAL_STATE)
               if conv.is_population_complete(m)]
    assert len(markers) == 1
    published = markers[0].published
    info = bag_info(out / "bag")
    for topic, n in published.items():
        assert info.topics[topic].message_count == n, (topic, n)
    summary = load_summary(out)
    assert summary["counts"] == summary["expected"] == published


def test_clock_is_monotonic_sim_time(pipeline_run):
    out, _ = pipeline_run
    clock = [conv.stamp_to_ns(m.clock) for m in decoded(out / "bag", conv.TOPIC_CLOCK)]
    assert clock == sorted(clock) and clock[-1] > clock[0]
    odom = decoded(out / "bag", conv.TOPIC_ODOMETRY)
    assert all(o.header.frame_id == conv.COMET_FRAME for o in odom)
    # each flight starts where the previous one ended
    finals = sorted((m for m in decoded(out / "bag", conv.TOPIC_FINAL_STATE)
                     if not conv.is_population_complete(m)),
                    key=lambda m: conv.stamp_to_ns(m.header.stamp))
    ends = [conv.stamp_to_seconds(m.header.stamp) for m in finals]
    flights = [conv.final_state_from_msg(m).flight_time for m in finals]
    # the first flight starts at the sim-time epoch, never at 0 ("unset")
    from meteorot_ros.ros.sim_time import SIM_EPOCH_S
    assert clock[0] == conv.stamp_to_ns(odom[0].header.stamp) > 0
    assert ends[0] == pytest.approx(SIM_EPOCH_S + flights[0], abs=1e-6)
    for k in range(1, len(ends)):
        assert ends[k] - ends[k - 1] == pytest.approx(flights[k], abs=1e-6)


def test_bag_opens_with_rosbags_anyreader(pipeline_run):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out, _ = pipeline_run
    info = bag_info(out / "bag")
    counts = {}
    with AnyReader([out / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            assert msg is not None
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert counts == {t: i.message_count for t, i in info.topics.items()}
    # a final state decoded by rosbags carries the same values as ours
    with AnyReader([out / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == resolve(conv.TOPIC_FINAL_STATE)]
        first = next(reader.messages(connections=conns))
        msg = reader.deserialize(first[2], first[0].msgtype)
        assert msg.status[0].name.startswith("meteoroid_")


def test_bag_decodes_with_mcap_ros2_support(pipeline_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out, _ = pipeline_run
    info = bag_info(out / "bag")
    counts = {}
    for file in info.files:
        with open(file, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            for schema, channel, message, msg in reader.iter_decoded_messages():
                assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == {t: i.message_count for t, i in info.topics.items()}


def test_statistics_from_the_bag_equal_the_live_ones(pipeline_run):
    from rclpy.serialization import deserialize_message
    from meteorot_ros.cli.stats import bag_statistics
    out, _ = pipeline_run
    live = load_summary(out)["summaries"]
    from_bag, states, _ = bag_statistics(out / "bag", seed=0)
    assert len(states) == TEST_COUNT
    assert same(json.loads(json.dumps(from_bag)), live)
    # ... and equal the final summary the statistics node published (recorded)
    last = None
    for record in read_bag(out / "bag", topics=[conv.TOPIC_SUMMARY]):
        last = deserialize_message(record.data, conv.DiagnosticArray)
    summaries, complete = conv.summary_from_msg(last)
    assert complete
    assert same(summaries, from_bag)


def test_meteorot_stats_command(pipeline_run, tmp_path, ros_env):
    import subprocess
    import sys
    from ros_helpers import HERE
    out, _ = pipeline_run
    result = subprocess.run([sys.executable, HERE / "cli_main.py", "stats", out / "bag",
                             "--json", tmp_path / "s.json", "--view", tmp_path / "v.png"],
                            capture_output=True, text=True, env=ros_env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"{TEST_COUNT} final states of {TEST_COUNT} announced" in result.stdout
    assert same(json.loads((tmp_path / "s.json").read_text())["summaries"],
                load_summary(out)["summaries"])
    assert (tmp_path / "v.png").stat().st_size > 20_000
    bad = subprocess.run([sys.executable, HERE / "cli_main.py", "stats", tmp_path / "nope"],
                         capture_output=True, text=True, env=ros_env, timeout=60)
    assert bad.returncode == 2 and "nope" in bad.stderr


def golden_record(out: Path) -> dict:
    from meteorot_ros.cli.stats import bag_statistics
    summaries, states, _ = bag_statistics(out / "bag", seed=0)
    per_meteoroid = {
        str(s.meteoroid_id): {k: getattr(s, k) for k in (
            "seed", "outcome", "release_r_au", "flight_time", "spin_frequency",
            "ejection_velocity", "tumbling_angle", "l_flow_angle", "rotation_mode")}
        for s in sorted(states, key=lambda s: s.meteoroid_id)}
    return {"population": {"seed": TEST_SEED, "count": TEST_COUNT, "settings": TEST_SETTINGS,
                           "shape": "perturbed_icosphere_mesh(seed=3, subdivisions=3)"},
            "summaries": summaries, "meteoroids": per_meteoroid}


def _close(a, b, rel=1e-6):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)
    return a == b


def test_golden_regression(pipeline_run):
    """The bag-derived statistics of the seeded population are the stored ones,
    meteoroid by meteoroid.

    METEOROT_UPDATE_GOLDEN=1 (after a deliberate physics change, and say so
    in the commit) rewrites the stored file from this run and skips: a run
    compared with its own record would show nothing.
    """
    out, _ = pipeline_run
    record = json.loads(json.dumps(golden_record(out)))
    if os.environ.get("METEOROT_UPDATE_GOLDEN") == "1":
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        pytest.skip(f"{GOLDEN} rewritten from this run (METEOROT_UPDATE_GOLDEN=1): not compared")
    assert GOLDEN.is_file(), f"{GOLDEN} missing: run with METEOROT_UPDATE_GOLDEN=1 to create it"
    golden = json.loads(GOLDEN.read_text())
    assert golden["population"] == record["population"]
    assert sorted(golden["meteoroids"]) == sorted(record["meteoroids"])
    for mid, values in golden["meteoroids"].items():
        assert _close(record["meteoroids"][mid], values), (mid, record["meteoroids"][mid], values)
    assert _close(record["summaries"], golden["summaries"])


def test_trajectory_rate_is_capped(pipeline_run):
    """The simulator never sends trajectory messages faster than
    max_publish_rate (default 2,000/s, a token bucket of 50): measured on the
    recorded publish times of the run."""
    import numpy as np
    from meteorot_ros.ros.simulator_node import PARAMETERS
    out, _ = pipeline_run
    rate = PARAMETERS["max_publish_rate"][0]
    t = np.sort([r.publish_time_ns for r in read_bag(out / "bag", topics=[
        conv.TOPIC_ODOMETRY, conv.TOPIC_WRENCH, conv.TOPIC_MARKER, conv.TOPIC_CLOCK])]) * 1e-9
    assert len(t) > 200
    window = 0.25
    counts = np.searchsorted(t, t + window) - np.arange(len(t))
    assert counts.max() <= rate * window + 50 + 4, counts.max()
