"""The ROS-free sub-packages never import rclpy nor a ROS message package.

A fresh child Python process makes rclpy, rclpy.* and the ROS message
packages unimportable (a meta path finder that raises ImportError and
records the attempt), then imports every module of the ROS-free
sub-packages, found with pkgutil.walk_packages so that a new module is
covered without touching this test.  Any failed import, any attempt to
import a blocked name and any blocked module in sys.modules fails the test.
"""

import json
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import meteorot_ros

REPO = Path(__file__).resolve().parents[1]

ROS_FREE = ("meteorot_ros.physics", "meteorot_ros.shape_library", "meteorot_ros.population",
            "meteorot_ros.bags", "meteorot_ros.resources", "meteorot_ros.benchmark")
ROS_LAYERS = ("meteorot_ros.ros", "meteorot_ros.cli",   # may import rclpy
              "meteorot_ros.testing")   # bag-diff: decodes bags with rclpy (its compare is ROS-free)
# modules of the ROS layers that the `meteorot run` parent uses before it starts
# a node, and so must not import rclpy either
ROS_FREE_IN_ROS_LAYERS = ("meteorot_ros.ros.topics", "meteorot_ros.ros.parameters",
                          "meteorot_ros.ros.parameter_docs", "meteorot_ros.ros.shards",
                          "meteorot_ros.ros.dds", "meteorot_ros.cli.run")
BLOCKED = ("rclpy", "geometry_msgs", "nav_msgs", "std_msgs", "builtin_interfaces",
           "diagnostic_msgs", "visualization_msgs", "rosgraph_msgs", "rcl_interfaces")

BLOCKER = textwrap.dedent("""
    import sys
    BLOCKED = {blocked!r}
    ATTEMPTS = []

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                ATTEMPTS.append((name, CURRENT[0]))
                raise ImportError(f"{{name}} is blocked: ROS-free code must not import it")
            return None

    CURRENT = ["(start)"]
    assert not [m for m in sys.modules if m.split(".")[0] in BLOCKED], "already imported"
    sys.meta_path.insert(0, Block())
    sys.path.insert(0, {repo!r})
""")

IMPORT_ALL = BLOCKER + textwrap.dedent("""
    import importlib, json, pkgutil, traceback
    errors, modules = {{}}, []

    def failed(name):
        errors[name] = traceback.format_exc(limit=-3)

    for root in {roots!r}:
        CURRENT[0] = root
        try:
            package = importlib.import_module(root)
        except Exception:
            failed(root)
            continue
        modules.append(root)
        for info in pkgutil.walk_packages(getattr(package, "__path__", []), root + ".",
                                          onerror=failed):
            modules.append(info.name)
    for name in modules:
        CURRENT[0] = name
        try:
            importlib.import_module(name)
        except Exception:
            failed(name)
    leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    print(json.dumps({{"modules": modules, "errors": errors, "attempts": ATTEMPTS,
                      "leaked": leaked}}))
""")

BAG_ROUND_TRIP = BLOCKER + textwrap.dedent("""
    import os, tempfile
    from meteorot_ros.bags.reader import bag_topics, read_bag
    from meteorot_ros.bags.writer import BagWriter
    folder = os.path.join(tempfile.mkdtemp(), "b")
    with BagWriter(folder) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", b"\\x00\\x01\\x00\\x00" + bytes(8), 1)
    assert bag_topics(folder) == {{"/clock": ("rosgraph_msgs/msg/Clock", 1)}}
    assert [m.log_time_ns for m in read_bag(folder)] == [1]
    assert not ATTEMPTS and not [m for m in sys.modules if m.split(".")[0] in BLOCKED]
    print("ok")
""")


def run_child(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd=REPO)


def test_every_top_level_module_is_classified():
    """A new sub-package must be declared ROS-free (and so checked) or a ROS layer."""
    found = {f"meteorot_ros.{m.name}" for m in pkgutil.iter_modules(meteorot_ros.__path__)}
    assert found == set(ROS_FREE) | set(ROS_LAYERS)


def test_ros_free_modules_import_without_rclpy():
    out = run_child(IMPORT_ALL.format(blocked=BLOCKED, repo=str(REPO), roots=ROS_FREE))
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    modules = result["modules"]
    assert "meteorot_ros.bags.writer" in modules and "meteorot_ros.physics.spin" in modules
    assert len(modules) > len(ROS_FREE)
    assert result["errors"] == {}, "\n".join(f"{k}:\n{v}" for k, v in result["errors"].items())
    assert result["attempts"] == [], "imports of blocked names (name, while importing)"
    assert result["leaked"] == []


CHECK_PARAMETERS = BLOCKER + textwrap.dedent("""
    import importlib
    for name in {modules!r}:
        CURRENT[0] = name
        importlib.import_module(name)
    from meteorot_ros.cli.run import checked_parameters, merged_parameters
    checked = checked_parameters(merged_parameters([], {{"simulator": {{"size": 1}}}}))
    assert checked["simulator"]["size"] == 1.0
    try:
        checked_parameters({{"simulator": {{"size": -3}}}})
    except ValueError as exc:
        assert "simulator.size" in str(exc), exc
    else:
        raise AssertionError("size -3 accepted")
    assert not ATTEMPTS, ATTEMPTS
    assert not [m for m in sys.modules if m.split(".")[0] in BLOCKED]
    print("ok")
""")


def test_meteorot_run_checks_parameters_without_rclpy():
    out = run_child(CHECK_PARAMETERS.format(blocked=BLOCKED, repo=str(REPO),
                                            modules=ROS_FREE_IN_ROS_LAYERS))
    assert out.stdout.strip() == "ok", out.stderr


def test_a_bag_is_written_and_read_without_rclpy():
    out = run_child(BAG_ROUND_TRIP.format(blocked=BLOCKED, repo=str(REPO)))
    assert out.stdout.strip() == "ok", out.stderr


def test_the_bag_diff_comparison_is_ros_free():
    """meteorot_ros.testing decodes bags with rclpy when asked to, but the
    package and its comparison module (plain data in, report out) import
    without it."""
    code = BLOCKER.format(blocked=BLOCKED, repo=str(REPO)) + textwrap.dedent("""
        import meteorot_ros.testing, meteorot_ros.testing.compare, meteorot_ros.testing.sources
        assert not ATTEMPTS, ATTEMPTS
        assert not [m for m in sys.modules if m.split(".")[0] in BLOCKED]
        print("ok")
    """)
    out = run_child(code)
    assert out.stdout.strip() == "ok", out.stderr
