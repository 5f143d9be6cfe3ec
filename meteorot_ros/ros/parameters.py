"""The nodes' parameters as plain data: the one specification of them.

Each parameter of the `simulator` and `statistics` nodes is a `Parameter`
(name, kind, default, inclusive range or choices, description, read-only).
The nodes build their rcl ParameterDescriptors from these tables
(`declarations`), and `meteorot run` checks a whole merged parameter set
against them (`check_parameters`) in its parent process, before it creates
the run folder or starts any process -- so this module imports neither rclpy
nor a message package at module level (rcl_interfaces only inside
`ros_descriptor`).

`check_parameters` reads values as ROS would read the user's intent: an
integer given for a DOUBLE parameter is that number as a double, a string
that is a number in exponent form (`1e-6`, which YAML 1.1 reads as a string
but the ROS parameter parser as a double) is that double, "true"/"false" are
booleans; anything else of the wrong kind, a value out of range, an unknown
name or a name of the other node is refused with one line that names the
parameter, the value and what is allowed. Then the node-level rules run,
with the physics' own validators (`physics.gas.gas_model`,
`physics.drag.check_interaction`, `physics.ejection.IntegratorSettings`,
`shape_library.sets.shape_sets`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from meteorot_ros.physics.drag import INTERACTIONS, check_interaction
from meteorot_ros.physics.comet import COMET_FIELDS, COMET_PRESETS, comet_from_spec
from meteorot_ros.physics.ejection import METHODS, IntegratorSettings
from meteorot_ros.physics.gas import GAS_MODEL_NAMES, gas_model
from meteorot_ros.population.orbit import DEFAULT_RELEASE_MEASURE, RELEASE_MEASURES
from meteorot_ros.ros import topics

DOUBLE, INTEGER, STRING, BOOL, STRING_ARRAY = ("double", "integer", "string", "bool",
                                               "string_array")
class ParameterError(ValueError):
    """A node parameter value the specification refuses (one line naming it)."""


KIND_TEXT = {DOUBLE: "a number (double)", INTEGER: "an integer", STRING: "a string",
             BOOL: "a boolean (true or false)", STRING_ARRAY: "a list of strings"}


@dataclass(frozen=True)
class Parameter:
    name: str
    kind: str                               # DOUBLE, INTEGER, STRING, BOOL, STRING_ARRAY
    default: object
    description: str
    range: tuple | None = None              # inclusive (low, high) of a number
    choices: tuple | None = None            # the allowed strings
    read_only: bool = True

    def fresh_default(self):
        return list(self.default) if isinstance(self.default, (list, tuple)) else self.default

    def allowed(self) -> str:
        """What the parameter accepts, in words."""
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        if self.range is not None:
            return f"{KIND_TEXT[self.kind]} in [{self.range[0]}, {self.range[1]}]"
        return KIND_TEXT[self.kind]


def _table(*params: Parameter) -> dict:
    return {p.name: p for p in params}


CLOCK_MODES = ("batch", "paced", "follow")
COMET_STATE_SOURCES = ("orbit", "topic")
# the simulator's comet parameters: the preset's fields they override (0: do not)
COMET_PARAMETERS = dict(zip(("comet_radius", "comet_mass", "perihelion_au",
                             "semi_major_axis_au"), COMET_FIELDS))

SIMULATOR = _table(
    Parameter("gas_model", STRING, "M2002-050", "gas ejection model",
              choices=tuple(GAS_MODEL_NAMES)),
    Parameter("interaction", STRING, "diffuse", "gas-surface interaction",
              choices=tuple(INTERACTIONS)),
    Parameter("size", DOUBLE, 0.01, "meteoroid size D, equal-volume diameter [m]",
              range=(1e-5, 10.0)),
    Parameter("density", DOUBLE, 1600.0, "bulk density [kg m^-3]", range=(1.0, 2.0e4)),
    Parameter("shadowing", BOOL, True, "facet self-shadowing"),
    Parameter("release_measure", STRING, DEFAULT_RELEASE_MEASURE,
              "release points on the orbit uniform in time or in true anomaly (the "
              "paper's reading), both weighted by the gas production rate",
              choices=tuple(RELEASE_MEASURES)),
    Parameter("comet", STRING, "encke",
              "comet preset, as a campaign file's `comet:` (physics.comet.COMET_PRESETS)",
              choices=tuple(COMET_PRESETS)),
    Parameter("comet_radius", DOUBLE, 0.0, "nucleus radius Rc [m] (0: the preset's)",
              range=(0.0, 1.0e6)),
    Parameter("comet_mass", DOUBLE, 0.0, "nucleus mass Mc [kg] (0: the preset's)",
              range=(0.0, 1.0e20)),
    Parameter("perihelion_au", DOUBLE, 0.0, "orbit perihelion q [AU] (0: the preset's)",
              range=(0.0, 1.0e3)),
    Parameter("semi_major_axis_au", DOUBLE, 0.0,
              "orbit semi-major axis a [AU] (0: the preset's)", range=(0.0, 1.0e4)),
    Parameter("comet_state_source", STRING, "orbit",
              "orbit: each release draws its heliocentric distance on the comet's orbit; "
              "topic: from the latest heliocentric comet state a host publishes on "
              "meteorot/comet_state (releases wait for the first)",
              choices=COMET_STATE_SOURCES),
    Parameter("publish_comet_frame", BOOL, True,
              "publish the comet frame where tf2_msgs exists: <parent_frame> -> comet at the "
              "origin on /tf_static (orbit), <state frame> -> comet at each comet state on "
              "/tf (topic); false: the host publishes it"),
    Parameter("shape_sets", STRING_ARRAY, ("clay", "fragments", "gravel"),
              "shape sets to draw meteoroids from (folders of shapes_directory)"),
    Parameter("shapes_directory", STRING, "",
              "folder holding the shape sets (empty: the package's shapes/)"),
    Parameter("shape", STRING, "",
              "one mesh file for every meteoroid instead of the shape sets (empty: shape sets)"),
    Parameter("count", INTEGER, 100, "number of meteoroids this simulator integrates",
              range=(0, 100_000_000)),
    Parameter("first_index", INTEGER, 0,
              "population index (and meteoroid id) of the first meteoroid: shards use "
              "disjoint index ranges of one population", range=(0, 2**31 - 1)),
    Parameter("configuration", INTEGER, 0,
              "configuration index c of the campaign this population reproduces: meteoroid i "
              "draws from SeedSequence(seed, spawn_key=(c, i)); its id is c * 10^7 + i",
              range=(0, 200)),
    Parameter("seed", INTEGER, 1, "campaign seed; meteoroid i derives from (seed, i)",
              range=(0, 2**31 - 1)),
    Parameter("sample_interval", DOUBLE, 60.0,
              "simulation time between trajectory samples [s] (0: no trajectory streams)",
              range=(0.0, 1.0e7)),
    Parameter("markers", BOOL, True,
              "viewers: each meteoroid's mesh once per flight in its own frame, deleted at "
              "its end, and the nucleus in comet (false: no markers)"),
    Parameter("mesh_display_scale", DOUBLE, 1.0,
              "viewers: the markers' meshes drawn this many times their true size, so that "
              "millimetre bodies show at coma distances (1: true size)", range=(1.0, 1.0e7)),
    Parameter("marker_triangles", INTEGER, 200, "facets of the decimated marker mesh",
              range=(4, 100_000)),
    Parameter("max_publish_rate", DOUBLE, 2000.0,
              "cap on messages per second of wall clock over all trajectory streams",
              range=(1.0, 1.0e6), read_only=False),
    Parameter("trajectory_depth", INTEGER, topics.TRAJECTORY_DEPTH,
              "KEEP_LAST depth of the trajectory streams", range=(1, 1_000_000)),
    Parameter("workers", INTEGER, 2, "integrator processes (1: in this process)",
              range=(1, 256)),
    Parameter("publish_clock", BOOL, True, "publish /clock (sim time)"),
    Parameter("parent_frame", STRING, "world",
              "frame the comet frame hangs under on /tf_static (live, where tf2_msgs exists)"),
    Parameter("wait_for_subscribers", INTEGER, 1,
              "wait for this many final-state subscribers before starting (0: do not wait)",
              range=(0, 1000)),
    Parameter("subscriber_timeout", DOUBLE, 60.0,
              "seconds to wait for them before refusing to start", range=(0.0, 86400.0)),
    Parameter("ack_timeout", DOUBLE, 60.0,
              "seconds to wait at the end for every reliable subscriber to acknowledge",
              range=(0.0, 86400.0)),
    Parameter("method", STRING, IntegratorSettings.method,
              "integrator: splitting (DOP853 to 1.3 Rc, then the exact torque-free flow "
              "between kicks, 5 steps per rotation), averaging (the splitting from the "
              "surface, 20 steps per rotation inside 1.3 Rc, and the rotation-averaged slow "
              "equations where the torque is weak: poses of an averaged stretch carry its r, "
              "v and L, their attitude does not turn), dop853 all the way, or rk4 (classical "
              "RK4 with step doubling and local extrapolation, nothing projected)",
              choices=METHODS),
    Parameter("rtol", DOUBLE, 0.0,
              "relative tolerance of DOP853's step control, inside 1.3 Rc with the "
              "splitting, or of rk4's step doubling (0: its default)",
              range=(0.0, 1e-2)),
    Parameter("max_time", DOUBLE, 0.0, "flight time limit [s] (0: the integrator's default)",
              range=(0.0, 1e12)),
    Parameter("max_steps", INTEGER, 0, "step limit (0: the integrator's default)",
              range=(0, 2**62)),
    Parameter("exit_when_done", BOOL, True, "end the node after the population"),
    # co-simulation (docs/reference/ros-interface.md, "Co-simulation")
    Parameter("autostart", BOOL, True,
              "configure and activate at start (false: stay unconfigured for a lifecycle "
              "manager)"),
    Parameter("clock_mode", STRING, "batch",
              "batch: flights as fast as the integrators go on the simulator's own axis, "
              "/clock published per sample; paced: /clock at clock_rate Hz of wall time, "
              "advancing real_time_factor x wall time; follow: the host publishes /clock "
              "(needs use_sim_time true)", choices=CLOCK_MODES),
    Parameter("clock_rate", DOUBLE, 50.0, "paced: /clock messages per second of wall time",
              range=(0.1, 10000.0)),
    Parameter("real_time_factor", DOUBLE, 1.0,
              "paced: simulation seconds per second of wall time", range=(1e-6, 1e9),
              read_only=False),
    Parameter("lookahead", DOUBLE, -1.0,
              "paced / follow: how far ahead of the clock a sample may be published [s] "
              "(-1: the mode's default, one sample_interval in follow so that a tf lookup "
              "at the host's now can interpolate, 0 in paced)", range=(-1.0, 1e9)),
    Parameter("release_rate", DOUBLE, 0.0,
              "releases per second of simulation time at seeded Poisson times, so that "
              "flights overlap (0: each release at the end of the previous flight)",
              range=(0.0, 1e6)),
    Parameter("max_in_flight", INTEGER, 100_000,
              "most meteoroids in flight at once (a release waits for a free place)",
              range=(1, 10_000_000)),
    Parameter("diagnostics_period", DOUBLE, 1.0,
              "seconds of wall time between /diagnostics reports (0: none)",
              range=(0.0, 3600.0)),
)

STATISTICS = _table(
    Parameter("bag_path", STRING, "",
              "folder of the rosbag2 bag to record (created; must not exist); empty: "
              "do not record"),
    Parameter("summary_file", STRING, "", "JSON file for the final summary (empty: none)"),
    Parameter("shards", INTEGER, 1,
              "number of simulators (population_complete markers) that make the population",
              range=(1, 100000)),
    Parameter("summary_period", DOUBLE, 2.0, "seconds between summaries while results arrive",
              range=(0.05, 3600.0), read_only=False),
    Parameter("drain_timeout", DOUBLE, 10.0,
              "seconds to wait, once every marker is in, for trajectory messages still in "
              "flight", range=(0.0, 3600.0)),
    Parameter("exit_when_complete", BOOL, True,
              "end the node once the population is complete and the bag is closed"),
    Parameter("n_bootstrap", INTEGER, 1000,
              "bootstrap resamples for the statistical error of every median",
              range=(0, 1000000)),
    Parameter("bootstrap_seed", INTEGER, 0,
              "seed of the bootstrap generator (same input, same errors)", range=(0, 2**31 - 1)),
    Parameter("parent_frame", STRING, "world",
              "frame the comet frame hangs under on the bag's /tf_static"),
    Parameter("topics", STRING_ARRAY, topics.SIMULATOR_TOPICS,
              "topics to record (relative names resolve in the node's namespace)"),
    Parameter("host_topics", STRING_ARRAY, (),
              "a host's topics to record as well (e.g. [/spacecraft/odometry]; read at "
              "configure)", read_only=False),
    Parameter("host_topic_types", STRING_ARRAY, (),
              "the message type of each host_topics entry, in order (e.g. "
              "[nav_msgs/msg/Odometry])", read_only=False),
    Parameter("autostart", BOOL, True,
              "configure and activate at start (false: stay unconfigured for a lifecycle "
              "manager)"),
)

NODES = {"simulator": SIMULATOR, "statistics": STATISTICS}

# what rclpy declares on every node itself: accepted for either node (in a
# parameter file, by `meteorot run --set`), never declared by the nodes
BUILTIN = _table(
    Parameter("use_sim_time", BOOL, False,
              "ROS built-in: the node clock follows /clock (simulation time)",
              read_only=False),
)


# --- the nodes' descriptors ---------------------------------------------------------

def ros_descriptor(p: Parameter):
    """The rcl_interfaces ParameterDescriptor of `p` (imports rcl_interfaces)."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    kinds = {DOUBLE: ParameterType.PARAMETER_DOUBLE, INTEGER: ParameterType.PARAMETER_INTEGER,
             STRING: ParameterType.PARAMETER_STRING, BOOL: ParameterType.PARAMETER_BOOL,
             STRING_ARRAY: ParameterType.PARAMETER_STRING_ARRAY}
    text = p.description + (f" (one of: {', '.join(p.choices)})" if p.choices else "")
    d = ParameterDescriptor(description=text, type=kinds[p.kind], read_only=p.read_only)
    if p.range is not None and p.kind == INTEGER:
        d.integer_range = [IntegerRange(from_value=int(p.range[0]), to_value=int(p.range[1]),
                                        step=1)]
    elif p.range is not None and p.kind == DOUBLE:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.range[0]),
                                                     to_value=float(p.range[1]), step=0.0)]
    return d


def declarations(node: str) -> dict:
    """{name: (default, ParameterDescriptor)} of a node, for declare_parameter."""
    return {name: (p.fresh_default(), ros_descriptor(p)) for name, p in NODES[node].items()}


def declare(ros_node, declared: dict) -> dict:
    """Declare every (default, descriptor) of `declared` (see `declarations`)
    on `ros_node`; returns {name: value}. A value that ROS refuses (out of
    range, wrong type) is a ValueError naming the parameter."""
    from rclpy.parameter import Parameter as RosParameter
    values = {}
    for name, (default, descriptor) in declared.items():
        try:
            if isinstance(default, list) and not default:
                # rclpy reads [] as a byte array: an empty string array is declared
                # by its type, then set (unless the node was given a value)
                ros_node.declare_parameter(name, RosParameter.Type.STRING_ARRAY, descriptor)
                if ros_node.get_parameter_or(name).type_ == RosParameter.Type.NOT_SET:
                    ros_node.set_parameters([RosParameter(name, RosParameter.Type.STRING_ARRAY,
                                                          [])])
            else:
                ros_node.declare_parameter(name, default, descriptor)
        except Exception as exc:       # rclpy's own exceptions: name the parameter
            raise ParameterError(f"parameter {name!r}: {exc}") from None
        values[name] = ros_node.get_parameter(name).value
    return values


def defaults(node: str) -> dict:
    return {name: p.fresh_default() for name, p in NODES[node].items()}


# --- checking values ----------------------------------------------------------------

# a double in exponent form without a decimal point, which YAML 1.1 reads as a string
_EXPONENT_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _refuse(node, p, value, why):
    raise ParameterError(f"parameter {node}.{p.name}: {value!r} {why} (allowed: {p.allowed()})")


def coerce(node: str, p: Parameter, value):
    """`value` as parameter `p` reads it, or ValueError naming it."""
    kind = p.kind
    if value is None:
        _refuse(node, p, value, "is no value")
    if kind == DOUBLE:
        if isinstance(value, str) and _EXPONENT_FLOAT.fullmatch(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _refuse(node, p, value, f"is not a number ({type(value).__name__})")
        value = float(value)
        if math.isnan(value):
            _refuse(node, p, value, "is not a number")
    elif kind == INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            _refuse(node, p, value, f"is not an integer ({type(value).__name__})")
    elif kind == BOOL:
        if isinstance(value, str) and value.strip().lower() in ("true", "false"):
            value = value.strip().lower() == "true"
        if not isinstance(value, bool):
            _refuse(node, p, value, f"is not a boolean ({type(value).__name__})")
    elif kind == STRING:
        if not isinstance(value, str):
            _refuse(node, p, value, f"is not a string ({type(value).__name__})")
    elif kind == STRING_ARRAY:
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            _refuse(node, p, value, "is not a list of strings")
    if p.range is not None and not (p.range[0] <= value <= p.range[1]):
        _refuse(node, p, value, "is out of range")
    if p.choices is not None and value not in p.choices:
        _refuse(node, p, value, "is not a known value")
    return value


def check_parameters(params: dict) -> dict:
    """{node: {name: value}} checked and coerced; the defaults filled in.

    `params` holds the values given for each node (any subset of its
    parameters). Refuses (ValueError, one line) an unknown node, an unknown
    parameter name, one of the other node, a value of the wrong kind or out
    of range, then whatever the node-level rules (`check_simulator`,
    `check_statistics`) refuse.
    """
    out = {}
    for node, values in params.items():
        if node not in NODES:
            raise ParameterError(f"unknown node {node!r} (the nodes: {', '.join(NODES)})")
        table = {**NODES[node], **BUILTIN}
        checked = defaults(node)
        for name, value in (values or {}).items():
            if name not in table:
                others = [n for n in NODES if n != node and name in NODES[n]]
                if others:
                    raise ParameterError(f"parameter {node}.{name}: not a parameter of the {node} "
                                     f"node (it is one of the {others[0]} node's: "
                                     f"--set {others[0]}.{name}=...)")
                raise ParameterError(f"parameter {node}.{name}: unknown (the {node} node's "
                                 f"parameters: {', '.join(table)})")
            checked[name] = coerce(node, table[name], value)
        out[node] = checked
    if "simulator" in out:
        check_simulator(out["simulator"])
    if "statistics" in out:
        check_statistics(out["statistics"])
    return out


def comet(values: dict):
    """The simulator's Comet: its `comet` preset with the explicit fields that
    are not 0 (ValueError naming the parameters of a comet that cannot be)."""
    overrides = {field: float(values[name]) for name, field in COMET_PARAMETERS.items()
                 if float(values.get(name, 0.0)) > 0.0}
    try:
        return comet_from_spec(values.get("comet", "encke"), **overrides)
    except ValueError as exc:
        given = ", ".join(f"{n}={values[n]!r}" for n in COMET_PARAMETERS if n in values
                          and float(values[n]) > 0.0)
        raise ParameterError(f"parameters simulator.comet / {' / '.join(COMET_PARAMETERS)}: "
                         f"{exc} (comet {values.get('comet')!r}"
                         f"{', ' + given if given else ''})") from None


def integrator_settings(values: dict) -> dict:
    """The IntegratorSettings overrides of the simulator's values (0: the default)."""
    out = {"method": values["method"]}
    if values["rtol"] > 0.0:
        out["rtol"] = float(values["rtol"])
    if values["max_time"] > 0.0:
        out["max_time"] = float(values["max_time"])
    if values["max_steps"] > 0:
        out["max_steps"] = int(values["max_steps"])
    return out


_FRAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_/]*$")
_TYPE_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$")


def check_parent_frame(node: str, values: dict) -> None:
    """parent_frame: a TF frame name (no leading '/', as tf2 wants), not `comet`."""
    frame = values["parent_frame"]
    if not _FRAME_RE.match(frame) or frame == "comet":
        raise ParameterError(f"parameter {node}.parent_frame: {frame!r} is refused (allowed: a "
                         f"TF frame name such as 'world' or 'map', without a leading '/', "
                         f"other than 'comet')")


def check_simulator(values: dict) -> None:
    """The simulator's rules beyond kinds and ranges; ValueError naming the parameter.

    `use_sim_time` (rclpy's own parameter) counts where `values` holds it.
    """
    check_parent_frame("simulator", values)
    def fail(name, why):
        raise ParameterError(f"parameter simulator.{name}: {values[name]!r} {why}")

    if values.get("clock_mode") == "follow" and not values.get("use_sim_time", False):
        fail("clock_mode", "needs use_sim_time true (follow: the node clock is the "
                           "host's /clock; allowed: use_sim_time:=true, or clock_mode "
                           "batch or paced)")
    if values.get("clock_mode", "batch") != "batch" and values["sample_interval"] <= 0.0:
        fail("clock_mode", "needs sample_interval > 0 (paced and follow publish samples "
                           "as the clock reaches them)")

    comet(values)
    try:
        gas_model(values["gas_model"])
    except ValueError as exc:
        fail("gas_model", f"is refused: {exc}")
    try:
        check_interaction(values["interaction"])
    except ValueError as exc:
        fail("interaction", f"is refused: {exc}")
    for name in ("size", "density"):
        if not (math.isfinite(values[name]) and values[name] > 0.0):
            fail(name, "must be a positive number")
    try:
        IntegratorSettings.from_overrides(integrator_settings(values))
    except ValueError as exc:
        raise ParameterError(f"parameters simulator.method / rtol / max_time / max_steps: "
                         f"{exc}") from None
    if values["shape"]:
        if not Path(values["shape"]).is_file():
            fail("shape", "does not exist (allowed: a mesh file, or empty for the shape sets)")
    elif not values["shape_sets"]:
        raise ParameterError("parameter simulator.shape_sets: [] is empty and no "
                         "simulator.shape is given")
    if values["shapes_directory"] and not Path(values["shapes_directory"]).is_dir():
        fail("shapes_directory", "does not exist (allowed: a folder of shape sets, or empty "
                                 "for the package's shapes/)")
    if not values["shape"]:
        from meteorot_ros.shape_library.sets import shape_sets
        try:
            available = shape_sets(values["shapes_directory"] or None)
        except (ValueError, OSError) as exc:
            fail("shapes_directory", f"holds no shape sets: {exc}")
        unknown = [s for s in values["shape_sets"] if s not in available]
        if unknown:
            fail("shape_sets", f"names sets not in the shape library "
                               f"{values['shapes_directory'] or 'shapes/'}: "
                               f"{', '.join(unknown)} (it has {', '.join(sorted(available))})")


def check_statistics(values: dict) -> None:
    """The statistics node's rules beyond kinds and ranges."""
    check_parent_frame("statistics", values)
    unknown = [t for t in values["topics"] if topics.interface_name(t) is None]
    if unknown:
        raise ParameterError(f"parameter statistics.topics: unknown topic(s) {', '.join(unknown)} "
                         f"(known: {', '.join(topics.TOPICS)}, relative to the node's "
                         f"namespace, or resolved in another one)")
    if topics.TOPIC_FINAL_STATE not in [topics.interface_name(t) for t in values["topics"]]:
        raise ParameterError(f"parameter statistics.topics must include {topics.TOPIC_FINAL_STATE}")
    hosts, types = list(values["host_topics"]), list(values["host_topic_types"])
    if len(hosts) != len(types):
        raise ParameterError(f"parameters statistics.host_topics / host_topic_types: {hosts!r} and "
                         f"{types!r} must name as many topics as types")
    for topic, type_name in zip(hosts, types):
        if not _FRAME_RE.match(topic.lstrip("/")) or topic.endswith("/"):
            raise ParameterError(f"parameter statistics.host_topics: {topic!r} is not a topic name")
        if not _TYPE_RE.match(type_name):
            raise ParameterError(f"parameter statistics.host_topic_types: {type_name!r} is refused "
                             f"(allowed: <package>/msg/<Type>, e.g. nav_msgs/msg/Odometry)")
    if values["bag_path"] and Path(values["bag_path"]).exists():
        raise ParameterError(f"parameter statistics.bag_path: {values['bag_path']} already exists")
