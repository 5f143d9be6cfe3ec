"""Launch the meteorot simulator and statistics nodes on a ROS 2 installation.

    ros2 launch meteorot_ros meteorot.launch.py
    ros2 launch meteorot_ros meteorot.launch.py count:=20 bag_path:=/tmp/meteorot_bag
    ros2 launch meteorot_ros meteorot.launch.py shards:=2 count:=200

Parameters come from the package's config/simulator.yaml and
config/statistics.yaml (ROS 2 parameter files), then the launch arguments.
With shards:=K, K simulators run in namespaces /shard_<k>, each on its own
index range of the same seeded population, feeding the one statistics node.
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


def _nodes(context):
    share = get_package_share_directory("meteorot_ros")
    sim_params = os.path.join(share, "config", "simulator.yaml")
    stats_params = os.path.join(share, "config", "statistics.yaml")
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    count, shards, seed = int(value("count")), int(value("shards")), int(value("seed"))
    stats_overrides = {"shards": shards}
    if value("bag_path"):
        stats_overrides["bag_path"] = value("bag_path")
    if value("summary_file"):
        stats_overrides["summary_file"] = value("summary_file")
    actions = [Node(package="meteorot_ros", executable="statistics", name="statistics",
                    output="screen", parameters=[stats_params, stats_overrides])]
    base, extra = divmod(count, shards)
    first = 0
    for k in range(shards):
        n = base + (1 if k < extra else 0)
        overrides = {"count": n, "first_index": first, "seed": seed}
        if k > 0:
            overrides["publish_clock"] = False      # one /clock on the graph
        actions.append(Node(package="meteorot_ros", executable="simulator", name="simulator",
                            namespace=f"shard_{k}" if shards > 1 else "",
                            output="screen", parameters=[sim_params, overrides]))
        first += n
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("count", default_value="100",
                              description="meteoroids in the population"),
        DeclareLaunchArgument("seed", default_value="1", description="campaign seed"),
        DeclareLaunchArgument("shards", default_value="1",
                              description="simulator processes sharing the population"),
        DeclareLaunchArgument("bag_path", default_value="",
                              description="bag folder to record (must not exist)"),
        DeclareLaunchArgument("summary_file", default_value="",
                              description="JSON file for the final summary"),
        OpaqueFunction(function=_nodes),
    ])
