"""The names of the ROS interface's topics (docs/reference/ros-interface.md), ROS-free.

The meteorot streams have *relative* names (`meteorot/final_state`, ...):
a node resolves them under its own namespace, so a run in namespace /a
publishes and records /a/meteorot/final_state and never meets a run in /b.
`/clock` stays absolute: it is the one simulation clock of a graph that
every use_sim_time node subscribes to (remap it, `-r /clock:=/a/clock`, to
keep two runs' clocks apart; `meteorot run --namespace` does).

What goes on the wire and into a bag is the resolved (absolute) name; the
publishers count their messages under it and the bag records it. Readers
find a stream in a bag by its relative name in whatever namespace it was
recorded (`interface_name`, `bags.reader.read_bag(topics=[relative])`).

`conversions` maps the names to their message types; `parameters` needs them
(the statistics node's `topics` parameter) in a process that never imports
rclpy nor a message package (the `meteorot run` parent).
"""

TOPIC_FINAL_STATE = "meteorot/final_state"
TOPIC_ODOMETRY = "meteorot/odometry"
TOPIC_WRENCH = "meteorot/wrench"
TOPIC_INERTIA = "meteorot/inertia"
TOPIC_MARKER = "meteorot/marker"
TOPIC_SUMMARY = "meteorot/summary"
TOPIC_CLOCK = "/clock"
TOPIC_SWARM = "meteorot/swarm"          # every meteoroid in flight, one message per tick
TOPIC_DIAGNOSTICS = "/diagnostics"      # the simulator's health (diagnostic_msgs convention)
# the comet's heliocentric state, published by a host (comet_state_source: topic)
TOPIC_COMET_STATE = "meteorot/comet_state"

# every topic of the interface
TOPICS = (TOPIC_FINAL_STATE, TOPIC_ODOMETRY, TOPIC_WRENCH, TOPIC_INERTIA, TOPIC_MARKER,
          TOPIC_CLOCK, TOPIC_SUMMARY, TOPIC_SWARM, TOPIC_DIAGNOSTICS, TOPIC_COMET_STATE)
# the simulator's streams, which the statistics node records
SIMULATOR_TOPICS = (TOPIC_FINAL_STATE, TOPIC_INERTIA, TOPIC_ODOMETRY, TOPIC_WRENCH,
                    TOPIC_MARKER, TOPIC_CLOCK)
# the simulator's streams that live in its namespace (all but /clock)
NAMESPACED_SIMULATOR_TOPICS = tuple(t for t in SIMULATOR_TOPICS if not t.startswith("/"))

# KEEP_LAST depth of the trajectory streams (the simulator's `trajectory_depth`)
TRAJECTORY_DEPTH = 1000


def normalize_namespace(namespace: str | None) -> str:
    """`a/b`, `/a/b/`, `` -> `/a/b`, `/a/b`, `/` (ValueError for a malformed one)."""
    ns = "/" + (namespace or "").strip().strip("/")
    parts = ns.strip("/").split("/") if ns != "/" else []
    for part in parts:
        if not part or not (part[0].isalpha() or part[0] == "_") or \
                not all(c.isalnum() or c == "_" for c in part):
            raise ValueError(f"namespace {namespace!r} is not a ROS namespace "
                             f"(tokens of letters, digits and _, not starting with a digit)")
    return ns


def resolve(name: str, namespace: str | None = "/") -> str:
    """The absolute name of topic `name` for a node in `namespace`."""
    if name.startswith("/"):
        return name
    ns = normalize_namespace(namespace)
    return (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name


def interface_name(resolved: str) -> str | None:
    """The interface topic (a TOPICS entry) a resolved name is, in any namespace.

    `/a/meteorot/odometry` -> `meteorot/odometry`, `/clock` and a clock
    remapped into a namespace (`/a/clock`) -> `/clock`, and an interface name
    itself is itself; None for a topic not of the interface.
    """
    if resolved in TOPICS:
        return resolved
    for name in TOPICS:
        if not name.startswith("/") and resolved.endswith("/" + name):
            return name
    if resolved.endswith(TOPIC_CLOCK):
        return TOPIC_CLOCK
    return None


# TF: absolute, as tf2 has them (every TF listener reads /tf and /tf_static);
# the statistics node writes both into the bag itself, from the Odometry poses
# (bags.transforms), and the simulator publishes them live where tf2_msgs exists
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
