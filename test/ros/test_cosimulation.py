"""Co-simulation (docs/reference/ros-interface.md): a stand-in host process drives the
simulator and the recorder over real DDS (scenario_cosim.py), as a space
simulation would: through the standard lifecycle services, on its own
/clock or at a chosen real-time factor, with overlapping flights.

Every verdict reads what was published and received; no wall-clock figure
decides one except the pacing test's, which measures what it sets (rates
over 20 s, with the issue's tolerances)."""

from __future__ import annotations

import json
import math
import sys

import pytest

from ros_helpers import HERE, run_isolated, same
from meteorot_ros import cli


def scenario(case, tmp_path, ros_env, rock_mesh, timeout=300) -> dict:
    result = run_isolated([sys.executable, HERE / "scenario_cosim.py", case, tmp_path / case,
                           rock_mesh], ros_env, timeout=timeout)
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_a_lifecycle_client_drives_both_nodes_and_a_pause_changes_no_result(
        tmp_path, ros_env, rock_mesh, capsys):
    report = scenario("lifecycle", tmp_path, ros_env, rock_mesh)
    states = report["states"]
    assert states["simulator.start"] == states["statistics.start"] == "unconfigured"
    assert states["simulator.configured"] == states["statistics.configured"] == "inactive"
    assert states["simulator.active"] == states["statistics.active"] == "active"
    assert states["simulator.deactivated"] == "inactive"
    assert states["simulator.cleaned"] == states["statistics.cleaned"] == "unconfigured"
    assert all(report["transitions"].values()), report["transitions"]
    assert report["exits"] == [0, 0]                        # shutdown ends the processes
    # nothing on meteorot/* before activation, nor while inactive (2 s watched each)
    assert report["traffic_before_configure"] == 0
    assert report["traffic_while_inactive"] == 0
    assert report["traffic_while_deactivated"] == 0
    assert report["finals_at_pause"] < 12                   # the pause was mid-population
    assert len(report["final_ids"]) == 12
    assert report["reference_exits"] == [0, 0]
    # paused and resumed: the same final states, bit for bit, as the uninterrupted run
    status = cli.main(["bag-diff", str(tmp_path / "lifecycle" / "reference" / "bag"),
                       str(tmp_path / "lifecycle" / "bag"), "--json"])
    diff = json.loads(capsys.readouterr().out)
    assert diff["meteoroids"]["matched"] == 12, diff["meteoroids"]
    assert diff["meteoroids"]["agree"], diff["meteoroids"]
    del status      # the trajectories' stamps differ (the pause): only the states count
    # the sim-time bag: its log times are on the stamps' axis, and the
    # independent reader and `meteorot stats` agree with the live statistics
    bag = tmp_path / "lifecycle" / "bag"
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag], default_typestore=store) as reader:
        logged = {}
        for connection, log_time, raw in reader.messages():
            logged.setdefault(connection.topic, []).append(log_time)
            if connection.topic == "/meteorot/final_state":
                msg = reader.deserialize(raw, connection.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert log_time >= stamp
    assert all(t < 10**15 for times in logged.values() for t in times)    # sim, not wall
    assert all(times == sorted(times) for times in logged.values())
    stats_json = tmp_path / "stats.json"
    assert cli.main(["stats", str(bag), "--json", str(stats_json)]) == 0
    capsys.readouterr()
    live = json.loads((tmp_path / "lifecycle" / "summary.json").read_text())["summaries"]
    offline = json.loads(stats_json.read_text())
    offline = offline.get("summaries", offline)
    assert same(offline, live)


def test_a_configure_that_breaks_a_rule_fails_and_leaves_the_node_unconfigured(
        tmp_path, ros_env, rock_mesh):
    report = scenario("refused", tmp_path, ros_env, rock_mesh)
    assert report["configured"] is False
    assert report["state"] == "unconfigured"
    assert "clock_mode: 'follow' needs use_sim_time true" in report["log"]


def test_following_the_host_clock(tmp_path, ros_env, rock_mesh):
    report = scenario("follow", tmp_path, ros_env, rock_mesh)
    assert report["clock_publishers"] == report["clock_publishers_end"] == 1   # the host's
    assert report["samples"] >= 20 and report["meteoroids"] >= 1     # waited for
    assert report["min_stamp_s"] >= 5000.0
    assert report["max_ahead_s"] <= report["lookahead_s"]
    assert report["during_pause_beyond"] == 0
    # no meteoroid lost a sample: each is taken at the first step past k x 60 s
    assert report["largest_gap_s"] < 1.5 * 60.0
    # its bag replays onto a graph whose only /clock is the bag's
    assert report["replay_status"] == 0 and report["replayed_clocks"] > 0
    assert report["replay_clock_publishers"] in ([0, 1], [1])


@pytest.mark.slow     # measures wall-clock rates: its verdict needs an unloaded machine
def test_paced_clock_rate_and_real_time_factor(tmp_path, ros_env, rock_mesh):
    report = scenario("paced", tmp_path, ros_env, rock_mesh)
    for factor in ("1", "1000"):
        measured = report[factor]
        assert measured["wall_s"] > 19.0, measured
        assert abs(measured["clock_rate"] / 50.0 - 1.0) <= 0.10, measured
        assert abs(measured["factor"] / float(factor) - 1.0) <= 0.05, measured


def test_the_emitter_overlaps_flights_and_obeys_its_services(tmp_path, ros_env, rock_mesh):
    report = scenario("emitter", tmp_path, ros_env, rock_mesh)
    assert report["widest_swarm"] >= 5                      # 5 or more in flight at a stamp
    expected = report["rate"] * report["window_s"]
    assert abs(report["window_releases"] - expected) <= 3.0 * math.sqrt(expected), report
    assert report["set_emitting"] is True
    assert report["new_ids_after_stop"] == []
    assert report["unfinished_after_stop"] == []            # in flight: they all ended
    success, message = report["release_one"]
    assert success and int(message) >= 0
    assert report["release_one_samples"] > 10               # it flew
    assert report["swarms"] > 50
    assert report["swarm_mismatches"] == 0 and report["swarm_missing"] == 0
    assert report["diagnostics"] >= 5
    for key in ("state", "clock_mode", "real_time_factor_achieved", "in_flight", "released",
                "finished", "late_samples", "backpressure_waits"):
        assert key in report["diagnostic_keys"]
    assert report["last_diagnostics"]["clock_mode"] == "paced"


def test_wait_for_subscribers_counts_final_state_subscribers_only(tmp_path, ros_env, rock_mesh):
    report = scenario("waiting", tmp_path, ros_env, rock_mesh)
    odometry_only, final_states = report["odometry"], report["final_state"]
    assert odometry_only["status"] == 1 and odometry_only["final_states"] == 0
    assert "subscriber(s) of /meteorot/final_state" in odometry_only["log"]
    assert final_states["status"] == 0, final_states["log"]
    assert final_states["final_states"] == 2        # the meteoroid and population_complete
