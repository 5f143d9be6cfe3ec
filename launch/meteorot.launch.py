"""Launch the meteorot simulator and statistics nodes on a ROS 2 installation.

    ros2 launch meteorot_ros meteorot.launch.py
    ros2 launch meteorot_ros meteorot.launch.py count:=20 bag_path:=/tmp/meteorot_bag
    ros2 launch meteorot_ros meteorot.launch.py shards:=2 count:=200
    ros2 launch meteorot_ros meteorot.launch.py namespace:=run_a clock_in_namespace:=true

Parameters come from the package's config/simulator.yaml and
config/statistics.yaml (ROS 2 parameter files), then the launch arguments.
Topic names are relative: the run's streams are <namespace>/meteorot/...
(the namespace of an enclosing PushRosNamespace, then namespace:=). With
shards:=K, simulator k runs in <namespace>/shard_<k> on its own index range
of the same seeded population, its streams remapped into <namespace>, where
the one statistics node records them (meteorot_ros/ros/shards.py: the same
plan as `meteorot run --shards`; shards:=0 and shards > count are refused).
Keep discovery on the host (docs/ros-interface.md):
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=<yours>
Without a ROS installation, `meteorot run` does the same.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from meteorot_ros.ros.shards import run_plan


def _nodes(context):
    share = get_package_share_directory("meteorot_ros")
    params = {"simulator": os.path.join(share, "config", "simulator.yaml"),
              "statistics": os.path.join(share, "config", "statistics.yaml")}
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    # the namespace of the run: an enclosing PushRosNamespace, then namespace:=
    pushed = context.launch_configurations.get("ros_namespace", "") or ""
    namespace = "/".join(p.strip("/") for p in (pushed, value("namespace")) if p.strip("/"))
    try:
        count, shards, seed = int(value("count")), int(value("shards")), int(value("seed"))
        # the same plan as `meteorot run` (ROS-free): refuses shards < 1 and
        # shards > count with one line
        plan = run_plan(count, shards, namespace=namespace,
                        clock_in_namespace=value("clock_in_namespace").lower() == "true")
    except ValueError as exc:
        raise RuntimeError(f"meteorot.launch.py: {exc}") from None
    actions = []
    for node in plan:
        overrides = dict(node.parameters)
        if node.name == "simulator":
            overrides["seed"] = seed
        else:
            for name in ("bag_path", "summary_file"):
                if value(name):
                    overrides[name] = value(name)
        # an absolute namespace: the plan already holds the pushed one
        actions.append(Node(package="meteorot_ros", executable=node.name, name=node.name,
                            namespace=node.namespace, output="screen",
                            remappings=list(node.remappings),
                            parameters=[params[node.name], overrides]))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("count", default_value="100",
                              description="meteoroids in the population"),
        DeclareLaunchArgument("seed", default_value="1", description="campaign seed"),
        DeclareLaunchArgument("shards", default_value="1",
                              description="simulator processes sharing the population"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="ROS namespace of the run (below any pushed one)"),
        DeclareLaunchArgument("clock_in_namespace", default_value="false",
                              description="remap /clock to <namespace>/clock for the run"),
        DeclareLaunchArgument("bag_path", default_value="",
                              description="bag folder to record (must not exist)"),
        DeclareLaunchArgument("summary_file", default_value="",
                              description="JSON file for the final summary"),
        OpaqueFunction(function=_nodes),
    ])
