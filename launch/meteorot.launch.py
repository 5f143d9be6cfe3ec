"""Launch the meteorot simulator and statistics nodes on a ROS 2 installation.

    ros2 launch meteorot_ros meteorot.launch.py
    ros2 launch meteorot_ros meteorot.launch.py count:=20 bag_path:=/tmp/meteorot_bag
    ros2 launch meteorot_ros meteorot.launch.py shards:=2 count:=200
    ros2 launch meteorot_ros meteorot.launch.py namespace:=run_a clock_in_namespace:=true
    ros2 launch meteorot_ros meteorot.launch.py clock_mode:=paced comet:=67p rviz:=true
    ros2 launch meteorot_ros meteorot.launch.py clock_mode:=follow use_sim_time:=true

Parameters come from the package's config/simulator.yaml and
config/statistics.yaml (ROS 2 parameter files), then the launch arguments
(`ros2 launch meteorot_ros meteorot.launch.py --show-args` lists them). Every
argument that sets a node parameter is checked against the nodes' one
parameter specification (meteorot_ros/ros/parameters.py) before any node
starts, and so is the merged set: a bad value (`count:=abc`,
`clock_mode:=fast`) stops the launch with one line naming the argument, the
value and what is allowed. `use_sim_time` goes to both nodes (and RViz);
`rviz:=true` starts rviz2 with the package's rviz/meteorot.rviz (rviz2 is not
a dependency of the package: install ros-jazzy-rviz2 to use it).
Topic names are relative: the run's streams are <namespace>/meteorot/...
(the namespace of an enclosing PushRosNamespace, then namespace:=). With
shards:=K, simulator k runs in <namespace>/shard_<k> on its own index range
of the same seeded population, its streams remapped into <namespace>, where
the one statistics node records them (meteorot_ros/ros/shards.py: the same
plan as `meteorot run --shards`; shards:=0 and shards > count are refused).
The nodes take the ROS environment as it is (RMW_IMPLEMENTATION,
ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS, profiles);
to keep discovery on the host (docs/reference/ros-interface.md):
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=<yours>
Without a ROS installation, `meteorot run` does the same.

The `launch` and `launch_ros` modules are imported only where the launch
description is built, so that `launch_plan` (what the arguments start) is
plain Python.
"""

from pathlib import Path

import yaml

from meteorot_ros.ros import parameters as spec
from meteorot_ros.ros.shards import run_plan

# launch argument -> (the nodes it goes to, the parameter of the specification)
PARAMETER_ARGUMENTS = {
    "count": (("simulator",), "count"),
    "seed": (("simulator",), "seed"),
    "clock_mode": (("simulator",), "clock_mode"),
    "comet": (("simulator",), "comet"),
    "comet_state_source": (("simulator",), "comet_state_source"),
    "publish_comet_frame": (("simulator",), "publish_comet_frame"),
    "use_sim_time": (("simulator", "statistics"), "use_sim_time"),
    "shards": (("statistics",), "shards"),
    "bag_path": (("statistics",), "bag_path"),
    "summary_file": (("statistics",), "summary_file"),
}
# the arguments of the launch file alone, checked by the same rules
LAUNCH_ONLY = {
    "namespace": spec.Parameter("namespace", spec.STRING, "",
                                "ROS namespace of the run (below any pushed one)"),
    "clock_in_namespace": spec.Parameter("clock_in_namespace", spec.BOOL, False,
                                         "remap /clock to <namespace>/clock for the run"),
    "rviz": spec.Parameter("rviz", spec.BOOL, False,
                           "start rviz2 with the package's rviz/meteorot.rviz"),
}
# empty: the parameter file's value (the statistics node records no bag without one)
KEEP_WHEN_EMPTY = ("bag_path", "summary_file")
RVIZ_CONFIG = Path("rviz") / "meteorot.rviz"


def argument_spec(name: str) -> spec.Parameter:
    """The specification of launch argument `name`."""
    if name in LAUNCH_ONLY:
        return LAUNCH_ONLY[name]
    nodes, parameter = PARAMETER_ARGUMENTS[name]
    return {**spec.NODES[nodes[0]], **spec.BUILTIN}[parameter]


def argument_defaults() -> dict:
    """{argument: (default text, description)} of every launch argument."""
    out = {}
    for name in (*PARAMETER_ARGUMENTS, *LAUNCH_ONLY):
        p = argument_spec(name)
        default = p.default
        text = ("true" if default else "false") if isinstance(default, bool) else str(default)
        out[name] = (text, f"{p.description} (allowed: {p.allowed()})")
    return out


def checked_argument(name: str, text: str):
    """The value of launch argument `name` given as `text`, read as ROS reads
    `-p name:=text` and checked by the specification; ValueError (one line
    naming the argument, the value and what is allowed) otherwise."""
    p = argument_spec(name)
    value = text
    if p.kind != spec.STRING:
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            pass                                # refused below as the text it is
    node = PARAMETER_ARGUMENTS[name][0][0] if name in PARAMETER_ARGUMENTS else "launch"
    try:
        return spec.coerce(node, p, value)
    except ValueError as exc:
        raise ValueError(f"launch argument {name}:={text!r} is refused: {exc}") from None


def _parameter_file(path: Path) -> dict:
    data = yaml.safe_load(Path(path).read_text()) or {}
    (section,) = data.values()
    return dict(section.get("ros__parameters") or {})


def launch_plan(arguments: dict, share, pushed_namespace: str = "") -> list:
    """What the launch arguments start: [{package, executable, name, namespace,
    remappings, parameters}] (the statistics node, the simulators, RViz).

    `arguments` holds the argument texts (every argument of
    `argument_defaults`), `share` the package's share folder. Every value and
    then the merged parameter set of each node are checked before anything is
    returned: ValueError, one line, otherwise.
    """
    share = Path(share)
    values = {name: checked_argument(name, arguments[name]) for name in argument_defaults()}
    files = {node: share / "config" / f"{node}.yaml" for node in spec.NODES}
    given = {node: {} for node in spec.NODES}
    for name, (nodes, parameter) in PARAMETER_ARGUMENTS.items():
        if name in KEEP_WHEN_EMPTY and not values[name]:
            continue
        for node in nodes:
            given[node][parameter] = values[name]
    # the node-level rules too (follow needs sim time), on what the nodes will have
    spec.check_parameters({node: {**_parameter_file(path), **given[node]}
                           for node, path in files.items()})
    namespace = "/".join(p.strip("/") for p in (pushed_namespace, values["namespace"])
                         if p.strip("/"))
    count, shards = values["count"], values["shards"]
    # the same plan as `meteorot run` (ROS-free): refuses shards > count in one line
    plan = run_plan(count, shards, namespace=namespace,
                    clock_in_namespace=values["clock_in_namespace"])
    launched = []
    for node in plan:
        overrides = {**given[node.name], **node.parameters}     # a shard's own index range
        launched.append({"package": "meteorot_ros", "executable": node.name,
                         "name": node.name, "namespace": node.namespace,
                         "remappings": list(node.remappings),
                         "parameters": [str(files[node.name]), overrides]})
    if values["rviz"]:
        launched.append(_rviz(share, plan[0], values["use_sim_time"]))
    return launched


def _rviz(share: Path, recorder, use_sim_time: bool) -> dict:
    """rviz2 in the run's namespace, with the run's clock."""
    config = share / RVIZ_CONFIG
    if not config.is_file():
        raise ValueError(f"launch argument rviz:='true' is refused: no RViz config {config} "
                         f"(allowed: rviz:=false)")
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        get_package_prefix("rviz2")
    except PackageNotFoundError:
        raise ValueError("launch argument rviz:='true' is refused: rviz2 is not installed "
                         "(install ros-jazzy-rviz2; allowed: rviz:=false)") from None
    return {"package": "rviz2", "executable": "rviz2", "name": "rviz2",
            "namespace": recorder.namespace, "remappings": list(recorder.remappings),
            "parameters": [{"use_sim_time": use_sim_time}],
            "arguments": ["-d", str(config)]}


def _nodes(context):
    from ament_index_python.packages import get_package_share_directory
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node
    arguments = {name: LaunchConfiguration(name).perform(context)
                 for name in argument_defaults()}
    # the namespace of the run: an enclosing PushRosNamespace, then namespace:=
    pushed = context.launch_configurations.get("ros_namespace", "") or ""
    try:
        launched = launch_plan(arguments, get_package_share_directory("meteorot_ros"), pushed)
    except ValueError as exc:           # one line: launch prints the message alone
        raise RuntimeError(f"meteorot.launch.py: {exc}") from None
    # an absolute namespace: the plan already holds the pushed one
    return [Node(output="screen", **node) for node in launched]


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in argument_defaults().items()),
        OpaqueFunction(function=_nodes),
    ])
