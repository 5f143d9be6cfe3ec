"""Composed (one process) and sharded (two simulators, one statistics node)
runs give exactly the result of the reference separate-process run."""

from __future__ import annotations

import json

from ros_helpers import TEST_COUNT, load_summary, meteorot_run, same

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
