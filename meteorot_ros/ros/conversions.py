"""Core objects <-> ROS 2 messages, in one place.

The simulator node, the statistics node, `meteorot stats BAG`, the replay
tool and the tests all read and write messages through these functions and
nothing else, so a bag can only ever mean one thing.

Identity. Every per-meteoroid message names its meteoroid through a frame:
`meteoroid_<id>` is the body frame of meteoroid <id> (physics spec section
1), carried as Odometry.child_frame_id, WrenchStamped/InertiaStamped
header.frame_id, a mesh Marker's id in Marker.ns "meteoroid" (and its
header.frame_id; `markers` builds them), and the final state's
DiagnosticStatus.name / hardware_id.

Final state. diagnostic_msgs/DiagnosticArray with one DiagnosticStatus:
name and hardware_id `meteoroid_<id>`, message = outcome, level OK for
`ejected` and WARN otherwise, values = every FinalState field as a KeyValue
(floats as repr(), which round-trips bit for bit, NaN included; bools as
"true"/"false"). The same topic carries, once per simulator at its end, a
`population_complete` status (see `population_complete_msg`), so that in the
reliable, ordered stream of one publisher it follows the last final state.

Stamps are simulation time (`stamp_from_seconds`), from `sim_time.SIM_EPOCH_NS`.

Release direction. A flight is integrated along +x; meteoroid <id> is
published turned by `physics.spin.release_rotation` of its final state's
release direction (`release_quaternion`): its pose in `comet` (position and
orientation), and so its TF and the mesh Marker that TF carries, are turned;
what is in the body frame (Odometry twist, WrenchStamped, InertiaStamped, the
Marker's points) does not turn with it and is published as integrated, bit
for bit.

Markers. `meteorot/marker` is a visualization_msgs/MarkerArray: the scene
of the viewers (the nucleus, the meshes in flight in their own frames),
built in `markers`.

TF. `odometry_transform` is the comet -> meteoroid_<id> transform of an
Odometry (its pose, its stamp); `bags.transforms` writes it as TFMessage CDR
for the bag, `tf_message` builds the live message where tf2_msgs exists.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (Inertia, InertiaStamped, Point, Pose, Quaternion,
                               Vector3, WrenchStamped)
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from meteorot_ros.bags.transforms import Transform
from meteorot_ros.physics.final_state import FinalState
from meteorot_ros.physics.spin import conjugate, quaternion_multiply, release_rotation, rotate
from meteorot_ros.ros.topics import (  # noqa: F401
    SIMULATOR_TOPICS, TOPIC_CLOCK, TOPIC_COMET_STATE, TOPIC_DIAGNOSTICS, TOPIC_FINAL_STATE,
    TOPIC_INERTIA, TOPIC_MARKER, TOPIC_ODOMETRY, TOPIC_SUMMARY, TOPIC_SWARM, TOPIC_WRENCH,
    interface_name)
from meteorot_ros.ros.topics import TOPIC_TF, TOPIC_TF_STATIC  # noqa: F401

COMET_FRAME = "comet"
METEOROID_FRAME_PREFIX = "meteoroid_"
MARKER_NAMESPACE = "meteoroid"
POPULATION_COMPLETE = "population_complete"
SUMMARY_PREFIX = "meteorot/"

# topic -> message type, the streams of the ROS interface (docs/reference/ros-interface.md);
# the names (and SIMULATOR_TOPICS) live in the ROS-free `topics`
TOPIC_TYPES = {
    TOPIC_FINAL_STATE: DiagnosticArray,
    TOPIC_ODOMETRY: Odometry,
    TOPIC_WRENCH: WrenchStamped,
    TOPIC_INERTIA: InertiaStamped,
    TOPIC_MARKER: MarkerArray,
    TOPIC_CLOCK: Clock,
    TOPIC_SUMMARY: DiagnosticArray,
    TOPIC_SWARM: PointCloud2,
    TOPIC_DIAGNOSTICS: DiagnosticArray,
    TOPIC_COMET_STATE: Odometry,
}


def topic_type(topic: str):
    """The message class of an interface topic, relative or resolved in any namespace."""
    return TOPIC_TYPES[interface_name(topic) or topic]


def type_name(msg_class) -> str:
    """'geometry_msgs/msg/WrenchStamped' for the class WrenchStamped."""
    module = msg_class.__module__.split(".")
    return f"{module[0]}/msg/{msg_class.__name__}"


def message_class(name: str):
    """The message class for 'pkg/msg/Type' (or 'pkg/Type')."""
    import importlib
    parts = name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"not a message type name: {name!r}")
    module = importlib.import_module(f"{parts[0]}.msg")
    return getattr(module, parts[2])


# --- time -------------------------------------------------------------------

def stamp_from_seconds(seconds: float) -> Time:
    ns = int(round(float(seconds) * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_from_ns(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_to_seconds(stamp: Time) -> float:
    return stamp_to_ns(stamp) * 1e-9


def clock_msg(seconds: float) -> Clock:
    return Clock(clock=stamp_from_seconds(seconds))


# --- identity -----------------------------------------------------------------

def meteoroid_frame(meteoroid_id: int) -> str:
    return f"{METEOROID_FRAME_PREFIX}{int(meteoroid_id)}"


def meteoroid_id_from_frame(frame_id: str) -> int:
    if not frame_id.startswith(METEOROID_FRAME_PREFIX):
        raise ValueError(f"not a meteoroid frame: {frame_id!r}")
    return int(frame_id[len(METEOROID_FRAME_PREFIX):])


def meteoroid_id_of(msg) -> int:
    """The meteoroid a per-meteoroid message belongs to, whatever its type."""
    if isinstance(msg, Odometry):
        return meteoroid_id_from_frame(msg.child_frame_id)
    if isinstance(msg, (WrenchStamped, InertiaStamped)):
        return meteoroid_id_from_frame(msg.header.frame_id)
    if isinstance(msg, Marker) and msg.ns == MARKER_NAMESPACE:
        return int(msg.id)
    if isinstance(msg, DiagnosticArray) and len(msg.status) == 1:
        return meteoroid_id_from_frame(msg.status[0].name)
    raise ValueError(f"no meteoroid identity in a {type(msg).__name__}")


# --- final state ----------------------------------------------------------------

_FIELD_TYPES = {f.name: f.type for f in dataclasses.fields(FinalState)}
_DEFAULTED = {f.name for f in dataclasses.fields(FinalState)
              if f.default is not dataclasses.MISSING}


def _format_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)            # shortest repr: round-trips bit for bit
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (np.floating,)):
        return repr(float(value))
    return str(value)


def _parse_value(name: str, text: str):
    kind = _FIELD_TYPES[name]
    if kind in ("float", float):
        return float(text)
    if kind in ("int", int):
        return int(text)
    if kind in ("bool", bool):
        if text not in ("true", "false"):
            raise ValueError(f"final state field {name}: not a bool: {text!r}")
        return text == "true"
    return text


def final_state_status(state: FinalState) -> DiagnosticStatus:
    level = DiagnosticStatus.OK if state.ejected else DiagnosticStatus.WARN
    frame = meteoroid_frame(state.meteoroid_id)
    values = [KeyValue(key=name, value=_format_value(getattr(state, name)))
              for name in _FIELD_TYPES]
    return DiagnosticStatus(level=level, name=frame, message=str(state.outcome),
                            hardware_id=frame, values=values)


def final_state_to_msg(state: FinalState, stamp_seconds: float) -> DiagnosticArray:
    """The final-state message of one meteoroid (stamp: sim time of its end)."""
    return DiagnosticArray(header=Header(stamp=stamp_from_seconds(stamp_seconds),
                                         frame_id=COMET_FRAME),
                           status=[final_state_status(state)])


def final_state_from_status(status: DiagnosticStatus) -> FinalState:
    values = {kv.key: kv.value for kv in status.values}
    missing = [name for name in _FIELD_TYPES if name not in values and name not in _DEFAULTED]
    if missing:
        raise ValueError(f"final state {status.name}: missing fields {', '.join(missing)}")
    # a field with a default (release_direction_*) is absent from older bags
    return FinalState(**{name: _parse_value(name, values[name]) for name in _FIELD_TYPES
                         if name in values})


def is_population_complete(msg: DiagnosticArray) -> bool:
    return len(msg.status) == 1 and msg.status[0].name == POPULATION_COMPLETE


def final_state_from_msg(msg: DiagnosticArray) -> FinalState:
    """Inverse of `final_state_to_msg` (ValueError on any other message)."""
    if len(msg.status) != 1 or not msg.status[0].name.startswith(METEOROID_FRAME_PREFIX):
        raise ValueError("not a final-state message")
    return final_state_from_status(msg.status[0])


# --- population complete --------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PopulationComplete:
    """What one simulator announces at its end, after its last final state.

    `first_index` .. `first_index + count` are the population indices (and
    meteoroid ids) it simulated; `published` counts the messages it sent per
    topic, so that a recorder can tell when it holds all of them.
    """

    source: str                  # the simulator node's fully qualified name
    seed: int
    first_index: int
    count: int
    published: dict               # topic -> number of messages published
    end_time: float               # sim time at the end [s]
    first_id: int = -1            # meteoroid id of first_index (-1: = first_index)

    @property
    def meteoroid_ids(self) -> range:
        start = self.first_index if self.first_id < 0 else self.first_id
        return range(start, start + self.count)


def population_complete_msg(done: PopulationComplete) -> DiagnosticArray:
    values = [KeyValue(key="source", value=done.source),
              KeyValue(key="seed", value=str(int(done.seed))),
              KeyValue(key="first_index", value=str(int(done.first_index))),
              KeyValue(key="count", value=str(int(done.count))),
              KeyValue(key="first_id", value=str(int(done.first_id))),
              KeyValue(key="end_time", value=repr(float(done.end_time)))]
    values += [KeyValue(key=f"published:{topic}", value=str(int(n)))
               for topic, n in sorted(done.published.items())]
    status = DiagnosticStatus(level=DiagnosticStatus.OK, name=POPULATION_COMPLETE,
                              message=f"{done.count} meteoroids",
                              hardware_id=done.source, values=values)
    return DiagnosticArray(header=Header(stamp=stamp_from_seconds(done.end_time),
                                         frame_id=COMET_FRAME), status=[status])


def population_complete_from_msg(msg: DiagnosticArray) -> PopulationComplete:
    if not is_population_complete(msg):
        raise ValueError("not a population_complete message")
    values = {kv.key: kv.value for kv in msg.status[0].values}
    published = {key.split(":", 1)[1]: int(value) for key, value in values.items()
                 if key.startswith("published:")}
    return PopulationComplete(source=values["source"], seed=int(values["seed"]),
                              first_index=int(values["first_index"]),
                              count=int(values["count"]), published=published,
                              end_time=float(values["end_time"]),
                              first_id=int(values.get("first_id", -1)))


# --- trajectory samples --------------------------------------------------------

def _rotate_inverse(q_xyzw, v):
    x, y, z, w = q_xyzw
    return rotate((-x, -y, -z, w), v)


def _vector3(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _pose(position, attitude) -> Pose:
    return Pose(position=Point(x=float(position[0]), y=float(position[1]),
                               z=float(position[2])),
                orientation=Quaternion(x=float(attitude[0]), y=float(attitude[1]),
                                       z=float(attitude[2]), w=float(attitude[3])))


def release_quaternion(state: FinalState) -> np.ndarray:
    """The rotation (x, y, z, w) from a flight's +x frame onto its release direction."""
    return release_rotation(state.release_direction)


def published_pose(position, attitude, release=None):
    """(position, attitude) of an integrated sample turned onto the release
    direction `release` (a quaternion; None: +x, unturned)."""
    if release is None:
        return position, attitude
    return rotate(release, position), quaternion_multiply(release, attitude)


def flight_pose(position, attitude, release):
    """Inverse of `published_pose`: the pose back in the flight's +x frame."""
    back = conjugate(release)
    return rotate(back, position), quaternion_multiply(back, attitude)


def sample_to_odometry(sample, meteoroid_id: int, time_offset: float = 0.0,
                       release=None) -> Odometry:
    """Pose in `comet`, twist in the body frame `meteoroid_<id>` (REP-105 style).

    The pose is the sample's turned by the release rotation `release`
    (`published_pose`); twist.linear is the velocity expressed in the body
    frame, twist.angular the body angular velocity w (neither turns: body
    frame); stamp = time_offset + sample.t.
    """
    msg = Odometry()
    msg.header.stamp = stamp_from_seconds(time_offset + sample.t)
    msg.header.frame_id = COMET_FRAME
    msg.child_frame_id = meteoroid_frame(meteoroid_id)
    msg.pose.pose = _pose(*published_pose(sample.position, sample.attitude, release))
    msg.twist.twist.linear = _vector3(_rotate_inverse(sample.attitude, sample.velocity))
    msg.twist.twist.angular = _vector3(sample.angular_velocity)
    return msg


def odometry_velocity_comet(msg: Odometry) -> np.ndarray:
    """The comet-frame velocity of an Odometry (inverse of the body rotation)."""
    q = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    return rotate((q.x, q.y, q.z, q.w), (v.x, v.y, v.z))


def odometry_transform(msg: Odometry) -> Transform:
    """The comet -> meteoroid_<id> transform of an Odometry: its pose, its stamp."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return Transform(stamp_to_ns(msg.header.stamp), msg.header.frame_id, msg.child_frame_id,
                     (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def static_transform(parent_frame: str, stamp_ns: int) -> Transform:
    """`comet` under `parent_frame`: the nucleus centre, unrotated (/tf_static)."""
    return Transform(int(stamp_ns), parent_frame, COMET_FRAME, (0.0, 0.0, 0.0),
                     (0.0, 0.0, 0.0, 1.0))


def tf_message(transforms):
    """A live tf2_msgs/TFMessage of `Transform`s (ImportError without tf2_msgs)."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
    out = []
    for t in transforms:
        ts = TransformStamped()
        ts.header.stamp = stamp_from_ns(t.stamp_ns)
        ts.header.frame_id = t.parent
        ts.child_frame_id = t.child
        ts.transform.translation = _vector3(t.translation)
        r = t.rotation
        ts.transform.rotation = Quaternion(x=float(r[0]), y=float(r[1]), z=float(r[2]),
                                           w=float(r[3]))
        out.append(ts)
    return TFMessage(transforms=out)


def sample_to_wrench(sample, meteoroid_id: int, time_offset: float = 0.0) -> WrenchStamped:
    """Gas force and torque (about the centre of mass) in the body frame."""
    msg = WrenchStamped()
    msg.header.stamp = stamp_from_seconds(time_offset + sample.t)
    msg.header.frame_id = meteoroid_frame(meteoroid_id)
    msg.wrench.force = _vector3(sample.force)
    msg.wrench.torque = _vector3(sample.torque)
    return msg


# --- bodies ----------------------------------------------------------------------

def body_to_inertia(body, meteoroid_id: int, stamp_seconds: float) -> InertiaStamped:
    """Mass, centre of mass (the origin) and principal inertia, body frame."""
    i1, i2, i3 = (float(v) for v in body.inertia)
    return InertiaStamped(
        header=Header(stamp=stamp_from_seconds(stamp_seconds),
                      frame_id=meteoroid_frame(meteoroid_id)),
        inertia=Inertia(m=float(body.mass), com=Vector3(x=0.0, y=0.0, z=0.0),
                        ixx=i1, ixy=0.0, ixz=0.0, iyy=i2, iyz=0.0, izz=i3))


# --- summary -------------------------------------------------------------------------

def summary_to_msg(summaries: typing.Mapping[str, typing.Mapping], stamp_seconds: float,
                   *, complete: bool) -> DiagnosticArray:
    """One DiagnosticStatus per configuration, every statistic a KeyValue.

    `summaries` maps a configuration label (e.g. "M2002-050/diffuse/0.01")
    to its flat statistics (`Summary.as_dict()`); status name is
    "meteorot/<label>", message "complete" on the final summary, "partial"
    while results still arrive.
    """
    status = []
    for label, values in summaries.items():
        status.append(DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"{SUMMARY_PREFIX}{label}",
            message="complete" if complete else "partial", hardware_id="meteorot_statistics",
            values=[KeyValue(key=str(k), value=_format_summary_value(v))
                    for k, v in values.items()]))
    return DiagnosticArray(header=Header(stamp=stamp_from_seconds(stamp_seconds),
                                         frame_id=COMET_FRAME), status=status)


def _format_summary_value(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _parse_summary_value(text: str):
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def summary_from_msg(msg: DiagnosticArray) -> tuple[dict, bool]:
    """Inverse of `summary_to_msg`: ({label: {key: value}}, complete)."""
    summaries = {}
    complete = bool(msg.status)
    for status in msg.status:
        label = status.name[len(SUMMARY_PREFIX):] if status.name.startswith(
            SUMMARY_PREFIX) else status.name
        summaries[label] = {kv.key: _parse_summary_value(kv.value) for kv in status.values}
        complete = complete and status.message == "complete"
    return summaries, complete

