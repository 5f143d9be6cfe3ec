"""Composed (one process) and sharded (two simulators, one statistics node)
runs give exactly the result of the reference separate-process run."""

from __future__ import annotations

import json

from ros_helpers import TEST_COUNT, TEST_SEED, load_summary, meteorot_run, same

from meteorot_ros.bags.reader import bag_info
from meteorot_ros.ros.bag_states import final_states_from_bag


def _states(out):
    states, markers = final_states_from_bag(out / "bag")
    return {s.meteoroid_id: {k: v for k, v in s.as_row().items() if k != "wall_time"}
            for s in states}, markers


def test_composed_equals_separate_processes(pipeline_run, tmp_path, ros_env, rock_mesh):
    reference, _ = pipeline_run
    out = tmp_path / "composed"
    result = meteorot_run(out, ros_env, rock_mesh, "--composed")
    assert "composed" in result.stdout
    assert bag_info(out / "bag").complete
    assert same(_states(out)[0], _states(reference)[0])
    assert same(load_summary(out)["summaries"], load_summary(reference)["summaries"])
    summary = load_summary(out)
    assert summary["counts"] == summary["expected"]


def test_two_shards_equal_one_simulator(pipeline_run, tmp_path, ros_env, rock_mesh):
    """Simulators on index ranges [0, n) and [n, 2n) of the same seed, in two
    processes (namespaces /shard_0, /shard_1), feed one statistics node: the
    merged result equals the single simulator of 2n meteoroids. Each shard
    integrates in 2 worker processes here (the reference in-process)."""
    reference, _ = pipeline_run
    out = tmp_path / "shards"
    meteorot_run(out, ros_env, rock_mesh, "--shards", "2", "--workers", "2")
    states, markers = _states(out)
    assert sorted(markers) == ["/shard_0/simulator", "/shard_1/simulator"]
    assert sorted((m.first_index, m.count) for m in markers.values()) == \
        [(0, TEST_COUNT // 2), (TEST_COUNT // 2, TEST_COUNT - TEST_COUNT // 2)]
    assert same(states, _states(reference)[0])
    assert same(load_summary(out)["summaries"], load_summary(reference)["summaries"])
    summary = load_summary(out)
    assert summary["counts"] == summary["expected"]
    assert json.loads(json.dumps(summary["counts"]))["/meteorot/final_state"] == TEST_COUNT + 2


def test_simulator_meteoroids_are_the_campaigns(pipeline_run, tmp_path, rock_mesh):
    """Meteoroid i of the simulator is meteoroid (0, i) of a campaign
    (`population.meteoroid`) with the same seed and configuration: same draw,
    same FinalState."""
    import shutil
    from ros_helpers import TEST_SEED, TEST_SETTINGS
    from meteorot_ros.population.meteoroid import WorkerContext
    from meteorot_ros.ros import simulator_node
    reference, _ = pipeline_run
    library = tmp_path / "shapes" / "custom"
    library.mkdir(parents=True)
    shutil.copy(rock_mesh, library / "rock.ply")
    params = {name: default for name, (default, _) in simulator_node.PARAMETERS.items()}
    for key, value in TEST_SETTINGS.items():
        node, name = key.split(".")
        if node == "simulator":
            params[name] = type(params[name])(value)
    params.update(seed=TEST_SEED, count=TEST_COUNT, shape_sets=["custom"],
                  shapes_directory=str(tmp_path / "shapes"))
    config = simulator_node.campaign_config(params)
    context = WorkerContext(config)
    states, _ = _states(reference)
    for index in range(TEST_COUNT):
        row = context.simulate(0, index)
        expected = {k: v for k, v in row.items()
                    if k not in ("wall_time", "configuration", "index")}
        assert same(expected, states[index]), index


def test_simulator_release_measure_is_the_campaigns(rock_mesh):
    """simulator.release_measure reaches the campaign configuration the node
    flies with: the same draws, released where that measure puts them."""
    import numpy as np
    from meteorot_ros.population.meteoroid import WorkerContext
    from meteorot_ros.ros import simulator_node
    params = {name: default for name, (default, _) in simulator_node.PARAMETERS.items()}
    params.update(shape=str(rock_mesh), count=8)
    releases = {}
    for measure in ("time", "true_anomaly"):
        config = simulator_node.campaign_config({**params, "release_measure": measure})
        assert config.release_measure == measure
        context = WorkerContext(config)
        sampler = context.samplers[config.gas_models[0]]
        releases[measure] = [sampler.sample(np.random.default_rng(i))[0] for i in range(8)]
    # one uniform draw each: the true-anomaly release of the same draw lies nearer the Sun
    assert all(near <= far for near, far in zip(releases["true_anomaly"], releases["time"]))
    assert releases["true_anomaly"] != releases["time"]


def test_two_runs_in_two_namespaces_do_not_see_each_other(pipeline_run, tmp_path, ros_env,
                                                          rock_mesh):
    """Two `meteorot run`s at the same time on one ROS domain (the test
    session's, --domain-id) and one loopback, in namespaces /run_a and /run_b
    (the latter split over 2 shards, seed 8): each bag holds only its own
    namespace's streams (resolved names /run_x/meteorot/..., /run_x/clock),
    only its own simulators' meteoroids and markers, and every message its
    simulators published -- none of the other run's."""
    import sys
    from ros_helpers import HERE, meteorot_run_command, run_isolated
    from meteorot_ros.ros import topics
    reference, _ = pipeline_run
    domain = ros_env["ROS_DOMAIN_ID"]
    runs = {"run_a": (TEST_SEED, ()), "run_b": (TEST_SEED + 1, ("--shards", "2"))}
    commands = [meteorot_run_command(tmp_path / ns, rock_mesh, "--namespace", ns,
                                     "--domain-id", domain, *extra, seed=seed)
                for ns, (seed, extra) in runs.items()]
    result = run_isolated([sys.executable, HERE / "scenario_parallel.py", json.dumps(commands)],
                          ros_env, timeout=300)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    # they ran at the same time: both started before either ended
    assert max(r["started"] for r in report) < min(r["ended"] for r in report)
    assert all(f"ROS_DOMAIN_ID {domain}" in r["stdout"] for r in report), report
    for ns, (seed, extra) in runs.items():
        out = tmp_path / ns
        info = bag_info(out / "bag")
        assert info.complete
        expected_topics = {topics.resolve(t, ns) for t in topics.NAMESPACED_SIMULATOR_TOPICS}
        expected_topics |= {f"/{ns}/clock", f"/{ns}/meteorot/summary"}
        # the recorder's own TF, absolute as tf2 has it, from this run's odometry only
        expected_topics |= {topics.TOPIC_TF, topics.TOPIC_TF_STATIC}
        assert set(info.topics) == expected_topics, (ns, sorted(info.topics))
        assert info.topics[topics.TOPIC_TF].message_count == \
            info.topics[topics.resolve(topics.TOPIC_ODOMETRY, ns)].message_count
        states, markers = _states(out)
        sources = ([f"/{ns}/simulator"] if not extra else
                   [f"/{ns}/shard_0/simulator", f"/{ns}/shard_1/simulator"])
        assert sorted(markers) == sources
        assert all(m.seed == seed for m in markers.values())
        assert sorted(states) == list(range(TEST_COUNT))
        summary = load_summary(out)
        assert summary["counts"] == summary["expected"]
        assert summary["counts"][f"/{ns}/meteorot/final_state"] == TEST_COUNT + len(sources)
    # run_a is the reference population (seed 7) in another namespace: the same
    # meteoroids; run_b (seed 8) is another population
    assert same(_states(tmp_path / "run_a")[0], _states(reference)[0])
    assert not same(_states(tmp_path / "run_b")[0], _states(reference)[0])


def test_a_run_with_sim_time_completes(pipeline_run, tmp_path, ros_env, rock_mesh):
    """Both nodes with use_sim_time true (their clocks follow /clock, which
    stops with the simulator's last message): the run completes by itself,
    the bag and the summary are written and equal the reference run's."""
    reference, _ = pipeline_run
    out = tmp_path / "sim_time"
    meteorot_run(out, ros_env, rock_mesh, "--set", "simulator.use_sim_time=true",
                 "--set", "statistics.use_sim_time=true")
    params = (out / "params.yaml").read_text()
    assert params.count("use_sim_time: true") == 2
    assert bag_info(out / "bag").complete
    assert same(_states(out)[0], _states(reference)[0])
    summary = load_summary(out)
    assert summary["counts"] == summary["expected"]
    assert same(summary["summaries"], load_summary(reference)["summaries"])


def test_launch_and_run_refuse_shards_that_cannot_split_the_population():
    """The shard plan that `meteorot run --shards` and the launch file share
    (ros/shards.py, ROS-free): shards:=0 and more shards than meteoroids are
    refused with one line; otherwise disjoint, non-empty, contiguous ranges,
    and the names and remappings of every node."""
    import pytest
    from meteorot_ros.ros import shards
    with pytest.raises(ValueError, match=r"shards must be an integer >= 1.*got 0"):
        shards.run_plan(10, 0)
    with pytest.raises(ValueError, match=r"shards 4 > count 3: 1 simulator\(s\) would have "
                                         r"no meteoroid"):
        shards.run_plan(3, 4)
    with pytest.raises(ValueError, match="not a ROS namespace"):
        shards.run_plan(3, 1, namespace="1run")
    assert shards.shard_ranges(5, 7, 3) == [(5, 3), (8, 2), (10, 2)]
    assert shards.shard_ranges(0, 3, 3) == [(0, 1), (1, 1), (2, 1)]
    stats, *sims = shards.run_plan(5, 2, namespace="run_a", clock_in_namespace=True)
    assert (stats.name, stats.namespace, stats.parameters) == ("statistics", "/run_a",
                                                               {"shards": 2})
    assert stats.remappings == (("/clock", "/run_a/clock"),)
    assert [s.namespace for s in sims] == ["/run_a/shard_0", "/run_a/shard_1"]
    assert [s.parameters for s in sims] == [{"first_index": 0, "count": 3},
                                            {"first_index": 3, "count": 2,
                                             "publish_clock": False}]
    assert ("meteorot/final_state", "/run_a/meteorot/final_state") in sims[1].remappings
    assert sims[1].ros_arguments()[:4] == ["-r", "__ns:=/run_a/shard_1", "-r",
                                           "meteorot/final_state:=/run_a/meteorot/final_state"]
    # one simulator in the root namespace: no namespace, no remapping (the default run)
    stats, sim = shards.run_plan(4)
    assert sim.ros_arguments() == ["-p", "first_index:=0", "-p", "count:=4"]


def test_the_launch_file_uses_the_shared_plan():
    """launch/meteorot.launch.py (not runnable here: `launch` is not
    installed) takes its nodes from shards.run_plan, so its refusals are the
    ones tested above."""
    from ros_helpers import ROOT
    text = (ROOT / "launch" / "meteorot.launch.py").read_text()
    assert "from meteorot_ros.ros.shards import run_plan" in text
    assert "divmod" not in text and "run_plan(count, shards" in text
