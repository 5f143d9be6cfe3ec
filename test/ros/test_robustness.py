"""Recorder killed mid-run, bad parameters, replay with timing and /clock."""

from __future__ import annotations

import json
import sys

import pytest

from ros_helpers import HERE, TEST_SETTINGS, run_isolated
from meteorot_ros.cli.run import (load_param_file, merged_parameters, read_provenance,
                                  write_param_file, _parse_sets)
from meteorot_ros.bags.errors import IncompleteBagError
from meteorot_ros.bags.reader import bag_info, read_bag
from meteorot_ros.bags.repair import repair_bag
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros.topics import resolve


def _params_file(path, rock, **simulator):
    sets = [f"{k}={v}" for k, v in TEST_SETTINGS.items()]
    overrides = _parse_sets(sets)
    overrides["simulator"].update(shape=str(rock), seed=11, **simulator)
    overrides.setdefault("statistics", {}).update(summary_period=0.5)
    return write_param_file(merged_parameters([], overrides), path)


def test_params_file_records_the_resolved_integrator(tmp_path, rock_mesh, monkeypatch):
    """params.yaml says what rtol = 0 (the default) stood for, in a block the nodes skip."""
    import dataclasses
    from meteorot_ros.physics.ejection import IntegratorSettings
    path = _params_file(tmp_path / "params.yaml", rock_mesh, count=3, rtol=0.0)
    provenance = read_provenance(path)
    assert provenance["integrator"] == IntegratorSettings().resolved()
    assert provenance["kernel"].keys() == {"dynamics", "direction_table"}
    assert len(provenance["fingerprint_sha256"]) == 16
    assert load_param_file(path)["simulator"]["rtol"] == 0.0     # the ROS file is intact
    # another default rtol: another fingerprint, though no parameter changed
    names = [f.name for f in dataclasses.fields(IntegratorSettings)]
    defaults = list(IntegratorSettings.__init__.__defaults__)
    defaults[names.index("rtol")] = IntegratorSettings().rtol / 10
    monkeypatch.setattr(IntegratorSettings.__init__, "__defaults__", tuple(defaults))
    other = read_provenance(_params_file(tmp_path / "other.yaml", rock_mesh, count=3, rtol=0.0))
    assert other["integrator"]["rtol"] == provenance["integrator"]["rtol"] / 10
    assert other["fingerprint_sha256"] != provenance["fingerprint_sha256"]


def _decode_all(bag, allow_incomplete=False):
    from rclpy.serialization import deserialize_message
    from meteorot_ros.bags.transforms import TF_MESSAGE, decode_tf_message
    n = 0
    for record in read_bag(bag, allow_incomplete=allow_incomplete):
        if record.msgtype == TF_MESSAGE:         # tf2_msgs is not on PyPI: our decoder
            msg = decode_tf_message(record.data)
        else:
            msg = deserialize_message(record.data, conv.message_class(record.msgtype))
        assert msg is not None
        n += 1
    return n


# a population no machine flies while the scenario waits for two recorded
# final states (at most its 120 s deadline; here about 0.1 s a meteoroid): the
# signal comes mid-run by construction, not because the recorder is quick enough
MID_RUN_COUNT = 1_000_000


@pytest.mark.parametrize("signame", ["INT", "TERM", "KILL"])
def test_recorder_signalled_mid_run(signame, tmp_path, ros_env, rock_mesh):
    params = _params_file(tmp_path / "params.yaml", rock_mesh, count=MID_RUN_COUNT)
    result = run_isolated([sys.executable, HERE / "scenario_signal.py", tmp_path, signame,
                           params], ros_env, timeout=150)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["final_states_seen_before_signal"] >= 2, report
    bag = tmp_path / "bag"
    states = [m for m in read_bag(bag, topics=[conv.TOPIC_FINAL_STATE],
                                  allow_incomplete=signame == "KILL")]
    assert 2 <= len(states) < MID_RUN_COUNT, "the signal came mid-run"
    if signame in ("INT", "TERM"):
        # a clean close: footer, summary, metadata.yaml; any reader opens it
        assert report["statistics_status"] == 0, report
        info = bag_info(bag)
        assert info.complete and (bag / "metadata.yaml").is_file()
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            n = sum(1 for c, _, raw in reader.messages()
                    if reader.deserialize(raw, c.msgtype) is not None)
        assert n == info.message_count == _decode_all(bag)
    else:
        # killed hard: no footer, but every complete chunk is still readable
        assert report["statistics_status"] == -9, report
        with pytest.raises(IncompleteBagError, match="no metadata.yaml.*bag repair"):
            bag_info(bag)
        info = bag_info(bag, allow_incomplete=True)
        assert not info.complete
        n = _decode_all(bag, allow_incomplete=True)
        assert n == info.message_count > 0
        repaired = repair_bag(bag)
        assert bag_info(bag).complete, repaired
        assert _decode_all(bag) == n


def _start(module, env, *args):
    return [sys.executable, "-m", module, "--ros-args", *args]


@pytest.mark.parametrize("node, args, named", [
    ("simulator", ["-p", "size:=-0.01"], "size"),
    ("simulator", ["-p", "gas_model:=M2099-999"], "gas_model"),
    ("simulator", ["-p", "interaction:=sticky"], "interaction"),
    ("simulator", ["-p", "count:=-3"], "count"),
    ("simulator", ["-p", "sample_interval:=fast"], "sample_interval"),
    ("simulator", ["-p", "shape_sets:=[granite]"], "granite"),
    ("statistics", ["-p", "topics:=[/meteorot/final_state,/nope]"], "topics"),
    ("statistics", ["-p", "shards:=0"], "shards"),
])
def test_bad_parameters_are_refused_at_start_up(node, args, named, ros_env):
    # "at start-up": status 2 comes only from building the node (a ValueError
    # in runtime.node_main), before it runs; the timeout bounds a hang, nothing else
    result = run_isolated(_start(f"meteorot_ros.ros.{node}_node", ros_env, *args), ros_env,
                          timeout=120, check=False)
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert named in result.stderr and "error" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


RATE = 0.5


def _player_schedule(bag, topics, monkeypatch):
    """When BagPlayer.play sends each message of `topics`, on a clock that only
    its own waits advance (no DDS): its schedule, whatever the machine's speed."""
    import threading
    import types
    from meteorot_ros.ros import replay
    clock = types.SimpleNamespace(now=0.0)

    class Stop:
        def is_set(self):
            return False

        def wait(self, delay):
            clock.now += delay
            return False

    sent = []
    pub = types.SimpleNamespace(publish=lambda data: sent.append(clock.now))
    player = types.SimpleNamespace(bag=bag, topics=topics, allow_incomplete=False, rate=RATE,
                                   clock_from_stamps=False, pubs={t: pub for t in topics},
                                   published={t: 0 for t in topics}, done=threading.Event())
    monkeypatch.setattr(replay, "time", types.SimpleNamespace(monotonic=lambda: clock.now))
    replay.BagPlayer.play(player, Stop())
    return sent


def test_replay_republishes_with_timing_and_clock(pipeline_run, tmp_path, ros_env,
                                                  monkeypatch):
    """`meteorot replay BAG --rate 0.5 --use-sim-time` into a fresh statistics
    node with use_sim_time true: it records the same messages and derives the
    same statistics, paced at half the recorded speed, with the bag's /clock,
    and ends by itself although its clock stops with the last /clock."""
    import itertools
    reference, _ = pipeline_run
    result = run_isolated([sys.executable, HERE / "scenario_replay.py", reference / "bag",
                           tmp_path / "replayed", str(RATE), "sim"], ros_env, timeout=120)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    original = bag_info(reference / "bag")
    replayed = bag_info(tmp_path / "replayed")
    topics = [resolve(t) for t in conv.SIMULATOR_TOPICS]
    for topic in topics:
        assert replayed.topics[topic].message_count == original.topics[topic].message_count
    # the player's schedule (the topics it plays: those whose message package is
    # installed): each message at its recorded offset / RATE, the original
    # spacing stretched by 1/rate (one the bag stores behind a later one goes
    # out right after that one)
    from meteorot_ros.ros.replay import _importable
    played = sorted(t for t, i in original.topics.items() if _importable(i.msgtype))
    logs = [r.log_time_ns for r in read_bag(reference / "bag", topics=played)]
    due = [(log - logs[0]) * 1e-9 / RATE for log in logs]
    schedule = _player_schedule(reference / "bag", played, monkeypatch)
    assert schedule == pytest.approx(list(itertools.accumulate(due, max)), abs=1e-9)
    # the real play kept to it: its waits are never shorter, so it lasted at least
    # the schedule (0.005: the report's %.2f); a loaded machine only makes it
    # later, which bounds nothing but a hang
    assert report["play_seconds"] >= schedule[-1] - 0.005, (report["play_seconds"], schedule[-1])
    from meteorot_ros.cli.stats import bag_statistics
    from ros_helpers import same
    assert same(bag_statistics(tmp_path / "replayed")[0], bag_statistics(reference / "bag")[0])
    # the summary stream crossed from the statistics process to another one
    received = report["summaries_received"]
    assert received and received[-1]["complete"]
    assert same(json.loads(json.dumps(bag_statistics(reference / "bag")[0])),
                received[-1]["summaries"])
    # the recorded /clock went out again: the replayed bag's clock is the sim time
    def clock(bag):
        from rclpy.serialization import deserialize_message
        return [conv.stamp_to_ns(deserialize_message(r.data, conv.Clock).clock)
                for r in read_bag(bag, topics=[conv.TOPIC_CLOCK])]
    assert clock(tmp_path / "replayed") == clock(reference / "bag")
    # replayed CDR is byte-identical
    def payloads(bag):
        return sorted(r.data for r in read_bag(bag, topics=[conv.TOPIC_ODOMETRY]))
    assert payloads(tmp_path / "replayed") == payloads(reference / "bag")


@pytest.mark.slow
def test_no_final_state_is_lost_in_a_burst(tmp_path, ros_env, rock_mesh):
    """7,000 final states as fast as the publisher can, into a recorder that
    pauses to compute bootstrap summaries: beyond Fast DDS's default 5,000
    samples of a KEEP_ALL history, yet every one is recorded (back-pressure)."""
    n = 7000
    env = dict(ros_env, BURST_BOOTSTRAP="1000", BURST_PERIOD="0.2")
    result = run_isolated([sys.executable, HERE / "scenario_burst.py", tmp_path, n, rock_mesh],
                          env, timeout=240)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["statistics_status"] == 0, report
    info = bag_info(tmp_path / "bag")
    assert info.topics[resolve(conv.TOPIC_FINAL_STATE)].message_count == n + 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["meteoroids"] == n
    assert summary["counts"][resolve(conv.TOPIC_FINAL_STATE)] == n + 1


def test_meteorot_run_reports_a_mesh_the_simulator_refuses(tmp_path, ros_env):
    """A mesh file that exists but is no closed body is refused before the
    nodes start (the run's direction-table stage reads every mesh the
    population draws): status 2 and one line naming the parameter and the file.
    (Bad parameter values are refused before anything starts:
    test/cli/test_run_parameters.py.)"""
    import numpy as np
    import trimesh
    from ros_helpers import meteorot_run
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.update_faces(np.arange(len(mesh.faces)) > 2)
    broken = tmp_path / "broken_rock.stl"
    mesh.export(broken)
    with pytest.raises(AssertionError) as failure:
        meteorot_run(tmp_path / "run", ros_env, broken, timeout=90)
    text = str(failure.value)
    assert "-> 2" in text and "simulator.shape" in text and "broken_rock.stl" in text, text


def test_meteorot_run_reads_an_integer_for_a_double(tmp_path, ros_env, rock_mesh):
    """`--set simulator.sample_interval=120` (an integer, which the node's
    DOUBLE parameter would refuse as "expecting type DOUBLE") and rtol=1e-6
    (a string to YAML 1.1) are the doubles 120.0 and 1e-6: written so into
    params.yaml, and the run completes."""
    import yaml
    from ros_helpers import meteorot_run
    out = tmp_path / "run"
    meteorot_run(out, ros_env, rock_mesh, "--set=simulator.sample_interval=120",
                 "--set=simulator.rtol=1e-6", "--set=statistics.n_bootstrap=10", count=1,
                 timeout=150)
    written = yaml.safe_load((out / "params.yaml").read_text())["/**/simulator"]
    assert written["ros__parameters"]["sample_interval"] == 120.0
    assert type(written["ros__parameters"]["sample_interval"]) is float
    assert written["ros__parameters"]["rtol"] == 1e-6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meteoroids"] == 1
