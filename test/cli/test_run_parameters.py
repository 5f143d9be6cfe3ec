"""`meteorot run` checks every parameter before it starts anything.

Each bad value is refused by a real `meteorot run` subprocess with exit
status 2 and one line naming the parameter, the value and what is allowed;
the --output folder is never created, no ROS log is written and no other
Python process is started (a sitecustomize on PYTHONPATH records every
Python process that starts: only the `meteorot run` parent may). The checks
come from the nodes' own specification (`meteorot_ros.ros.parameters`), which
the parent process uses without importing rclpy.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

SITECUSTOMIZE = """
import os, sys
with open(os.path.join(os.environ["METEOROT_TEST_PROCESS_LOG"], str(os.getpid())), "w") as f:
    f.write(" ".join(sys.argv))
"""


@pytest.fixture
def refused_run(tmp_path):
    """Run `meteorot run ARGS` in tmp_path; (result, processes started, output folder)."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    processes = tmp_path / "processes"
    processes.mkdir()
    logs = tmp_path / "ros_logs"
    out = tmp_path / "out"
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(REPO), *paths]),
               METEOROT_TEST_PROCESS_LOG=str(processes), ROS_LOG_DIR=str(logs),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("METEOROT_IN_NETNS", None)

    def run(*args, output=True):
        command = [sys.executable, "-m", "meteorot_ros.cli", "run", "--no-plots", "--quiet"]
        if output:
            command += ["--output", str(out)]
        for old in processes.iterdir():
            old.unlink()
        # "before the start" is read from what it left (no ROS log, no other
        # process, no run folder), not timed; the timeout bounds a hang
        result = subprocess.run([*command, *map(str, args)], capture_output=True, text=True,
                                timeout=120, env=env, cwd=tmp_path)
        started_processes = [p.read_text() for p in processes.iterdir()]
        assert not logs.exists(), "a ROS log was written: a node was started"
        return result, started_processes, out
    return run


def _assert_refused(result, processes, out, *named):
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    line = lines[0]
    assert line.startswith("meteorot run: error: "), line
    for text in named:
        assert text in line, (text, line)
    assert result.stdout == "", "nothing announced: the run never started"
    assert not out.exists(), "the run folder was created"
    # (a sitecustomize sees `python -m meteorot_ros.cli run ...` as argv "-m run ...")
    assert len(processes) == 1 and processes[0].startswith("-m run "), \
        f"only the meteorot run parent may start: {processes}"


@pytest.mark.parametrize("args, named", [
    # negative size: refused with its range, before the simulator could announce it
    (["--set", "simulator.size=-3.0"], ["simulator.size", "-3.0", "out of range",
                                       "[1e-05, 10.0]"]),
    # an integer for a DOUBLE is that double: the negative size is reported, not the type
    (["--set", "simulator.size=-3"], ["simulator.size", "-3.0", "out of range",
                                     "[1e-05, 10.0]"]),
    (["--set", "simulator.size=big"], ["simulator.size", "'big'", "not a number",
                                      "a number (double)"]),
    (["--set", "simulator.sample_interval=fast"], ["simulator.sample_interval", "'fast'",
                                                  "not a number"]),
    (["--set", "simulator.count=2.5"], ["simulator.count", "2.5", "not an integer"]),
    (["--set", "simulator.gas_model=M2099-999"], ["simulator.gas_model", "'M2099-999'",
                                                  "M2002-050, M2002-002, J1995-100"]),
    (["--set", "simulator.interaction=sticky"], ["simulator.interaction", "'sticky'",
                                                "specular, diffuse"]),
    (["--set", "simulator.release_measure=orbit"], ["simulator.release_measure", "'orbit'",
                                                   "time, true_anomaly"]),
    (["--set", "simulator.sizee=0.01"], ["simulator.sizee", "unknown", "gas_model",
                                        "size", "exit_when_done"]),
    (["--set", "statistics.size=0.01"], ["statistics.size", "not a parameter of the "
                                         "statistics node", "simulator.size"]),
    (["--set", "simulator.n_bootstrap=10"], ["simulator.n_bootstrap", "statistics"]),
    (["--set", "simulator.count=0"], ["simulator.count", "0", "at least 1"]),
    (["--set", "simulator.workers=-2"], ["simulator.workers", "-2", "[1, 256]"]),
    (["--set", "simulator.workers=0"], ["simulator.workers", "0", "[1, 256]"]),
    (["--set", "simulator.shapes_directory=/no/such/shapes"],
     ["simulator.shapes_directory", "/no/such/shapes", "does not exist"]),
    (["--set", "simulator.shape_sets=[granite]"], ["simulator.shape_sets", "granite",
                                                  "clay, fragments, gravel"]),
    (["--set", "simulator.shape=/no/such/rock.ply"], ["simulator.shape",
                                                     "/no/such/rock.ply"]),
    (["--set", "simulator.shadowing=maybe"], ["simulator.shadowing", "'maybe'", "boolean"]),
    (["--set", "simulator.rtol=1e-20"], ["rtol", "1e-20"]),
    (["--set", "statistics.summary_period=0"], ["statistics.summary_period", "0.0",
                                               "[0.05, 3600.0]"]),
    (["--set", "statistics.topics=[/meteorot/final_state,/nope]"], ["statistics.topics",
                                                                   "/nope"]),
    (["--count", "0"], ["--count", "0"]),
    (["--workers", "-1"], ["--workers", "-1"]),
    (["--shards", "0"], ["--shards", "shards must be an integer >= 1", "got 0"]),
    (["--shards", "5", "--count", "3"], ["--shards", "shards 5 > count 3",
                                         "would have no meteoroid"]),
    (["--namespace", "1run"], ["--namespace", "not a ROS namespace"]),
    (["--domain-id", "0"], ["--domain-id", "1..232"]),
])
def test_a_bad_parameter_is_refused_before_anything_starts(args, named, refused_run):
    _assert_refused(*refused_run(*args), *named)


def test_a_bad_parameter_file_is_refused_before_anything_starts(refused_run, tmp_path):
    config = tmp_path / "mine.yaml"
    config.write_text("/**/simulator:\n  ros__parameters:\n    size: -3\n    count: 5\n")
    _assert_refused(*refused_run("--config", config), "simulator.size", "-3.0",
                    "out of range")
    config.write_text("statistics:\n  ros__parameters:\n    n_bootstrap: many\n")
    _assert_refused(*refused_run("--config", config), "statistics.n_bootstrap", "'many'",
                    "not an integer")


def test_the_default_run_folder_is_not_created_either(refused_run, tmp_path):
    result, processes, _ = refused_run("--set", "simulator.size=-3", output=False)
    _assert_refused(result, processes, tmp_path / "runs", "simulator.size", "-3.0")


# --- the checking function itself (ROS-free) ---------------------------------------

def test_values_are_coerced_as_the_nodes_read_them():
    from meteorot_ros.cli.run import checked_parameters
    checked = checked_parameters({
        "simulator": {"size": 1, "sample_interval": 120, "rtol": "1e-6", "shadowing": "false",
                      "count": 3},
        "statistics": {"summary_period": 1, "exit_when_complete": "True"}})
    sim, stats = checked["simulator"], checked["statistics"]
    assert sim["size"] == 1.0 and type(sim["size"]) is float
    assert sim["sample_interval"] == 120.0 and type(sim["sample_interval"]) is float
    assert sim["rtol"] == 1e-6 and type(sim["rtol"]) is float
    assert sim["shadowing"] is False and stats["exit_when_complete"] is True
    assert type(stats["summary_period"]) is float
    # every other parameter is there with its declared default
    from meteorot_ros.ros import parameters
    assert set(sim) == set(parameters.SIMULATOR) and set(stats) == set(parameters.STATISTICS)
    assert sim["count"] == 3 and sim["gas_model"] == parameters.SIMULATOR["gas_model"].default


def test_the_config_files_pass_the_check():
    from meteorot_ros.cli.run import checked_parameters, merged_parameters
    checked = checked_parameters(merged_parameters([], {}))
    assert checked["simulator"]["count"] == 100


def test_the_check_and_the_nodes_share_one_specification():
    """The nodes' ParameterDescriptors are built from `parameters`: same
    names, defaults, kinds and ranges."""
    pytest.importorskip("rcl_interfaces")
    from rcl_interfaces.msg import ParameterType
    from meteorot_ros.ros import parameters
    from meteorot_ros.ros import simulator_node, statistics_node
    kinds = {parameters.DOUBLE: ParameterType.PARAMETER_DOUBLE,
             parameters.INTEGER: ParameterType.PARAMETER_INTEGER,
             parameters.STRING: ParameterType.PARAMETER_STRING,
             parameters.BOOL: ParameterType.PARAMETER_BOOL,
             parameters.STRING_ARRAY: ParameterType.PARAMETER_STRING_ARRAY}
    for module, table in ((simulator_node, parameters.SIMULATOR),
                          (statistics_node, parameters.STATISTICS)):
        assert list(module.PARAMETERS) == list(table)
        for name, (default, descriptor) in module.PARAMETERS.items():
            p = table[name]
            assert default == p.fresh_default() and descriptor.type == kinds[p.kind], name
            assert descriptor.read_only == p.read_only
            ranges = list(descriptor.integer_range) + list(descriptor.floating_point_range)
            if p.range is None:
                assert not ranges, name
            else:
                (r,) = ranges
                assert (r.from_value, r.to_value) == p.range, name
