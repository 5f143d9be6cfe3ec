"""QoS per stream, chosen once here (docs/reference/ros-interface.md explains why).

Topics are named as in `topics` (relative) or resolved in any namespace
(`/a/meteorot/final_state`): `_stream` reads both.

- final state (meteorot/final_state): RELIABLE + TRANSIENT_LOCAL + KEEP_ALL.
  No final state may ever be lost: reliable retransmits, KEEP_ALL never
  overwrites an unacknowledged sample (the publisher blocks instead), and
  transient-local hands the whole history to a statistics node or recorder
  that joins late. The population_complete marker travels on the same
  writer, so it arrives after every final state of its simulator.
- mass properties (meteorot/inertia): the same (one small message per
  meteoroid, needed to interpret the other streams).
- trajectory (meteorot/odometry, meteorot/wrench) and
  /clock: RELIABLE + VOLATILE + KEEP_LAST(depth). Telemetry: a late joiner
  does not need the past, and under overload the oldest sample goes rather
  than the integrator stalling. The simulator decimates samples to
  `sample_interval` seconds of sim time and caps its wall-clock send rate
  (`max_publish_rate`) well below what one Python recorder takes (about
  5,000 msg/s), so in practice nothing is dropped (the tests count).
- summary (meteorot/summary): RELIABLE + TRANSIENT_LOCAL + KEEP_LAST(1):
  latched, a late subscriber gets the latest summary.
- viewers' scene (meteorot/marker, MarkerArray, `markers`): RELIABLE +
  TRANSIENT_LOCAL + KEEP_LAST(depth): a viewer that joins late (RViz with
  its Durability Policy set to Transient Local, as rviz/meteorot.rviz has
  it) gets the latest scenes, each of them the nucleus and every mesh in
  flight. A volatile subscriber matches too (and gets no history). The recorder
  subscribes volatile, like to the trajectory, so that it matches a marker
  publisher of either durability (a replay offers what was recorded).
"""

from __future__ import annotations

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros.topics import TRAJECTORY_DEPTH, interface_name


def final_state_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def inertia_qos() -> QoSProfile:
    return final_state_qos()


def trajectory_qos(depth: int = TRAJECTORY_DEPTH) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos(depth: int = TRAJECTORY_DEPTH) -> QoSProfile:
    # reliable publisher: matches both reliable and best-effort (ClockQoS)
    # subscribers
    return trajectory_qos(depth)


def comet_state_qos() -> QoSProfile:
    """The simulator's subscription to a host's comet state: BEST_EFFORT and
    VOLATILE match every publisher (reliable or not, latched or not); only
    the latest state counts. A host publishes it as it publishes odometry,
    periodically."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _stream(topic: str) -> str:
    """The interface name of a relative or resolved topic name."""
    return interface_name(topic) or topic


def summary_qos() -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def marker_qos(depth: int = TRAJECTORY_DEPTH) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def publisher_qos(topic: str, depth: int = TRAJECTORY_DEPTH) -> QoSProfile:
    """The QoS the simulator (or replay) offers on one of the streams."""
    topic = _stream(topic)
    if topic == conv.TOPIC_MARKER:
        return marker_qos(depth)
    if topic in (conv.TOPIC_FINAL_STATE,):
        return final_state_qos()
    if topic == conv.TOPIC_INERTIA:
        return inertia_qos()
    if topic == conv.TOPIC_SUMMARY:
        return summary_qos()
    if topic == conv.TOPIC_CLOCK:
        return clock_qos(depth)
    if topic == conv.TOPIC_DIAGNOSTICS:         # what diagnostic_aggregator expects
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return trajectory_qos(depth)


RECORDER_DEPTH = 1_000_000


def recorder_qos(topic: str) -> QoSProfile:
    """What the recorder requests: compatible with `publisher_qos`, and deep.

    RELIABLE + KEEP_LAST(RECORDER_DEPTH), not KEEP_ALL: measured here (Fast
    DDS 2.14), a KEEP_ALL reader stops at its default resource limit of 5,000
    samples and silently drops what a burst brings beyond it although the
    writer was told they arrived; a deep KEEP_LAST reader instead holds back
    its acknowledgements, so a KEEP_ALL writer waits (back-pressure) and
    nothing is lost. The history grows only as far as it is used.
    """
    topic = _stream(topic)
    if topic == conv.TOPIC_COMET_STATE or topic not in conv.TOPIC_TYPES:
        # a host's stream (its comet state, host_topics), reliable or not:
        # best effort records either
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL
                  if topic in (conv.TOPIC_FINAL_STATE, conv.TOPIC_INERTIA, conv.TOPIC_SUMMARY)
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORDER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def is_lossless(topic: str) -> bool:
    """Streams whose publisher must wait rather than drop (KEEP_ALL)."""
    return _stream(topic) in (conv.TOPIC_FINAL_STATE, conv.TOPIC_INERTIA)


# --- replay: offer what was recorded -------------------------------------------

def profile_from_dict(data: dict) -> QoSProfile:
    """Inverse of `profile_dict` (for replay: offer what was recorded)."""
    # discovered endpoints report history "unknown": replay then keeps all
    history = HistoryPolicy.KEEP_LAST if str(data.get("history")) == "keep_last" \
        else HistoryPolicy.KEEP_ALL
    reliability = ReliabilityPolicy.BEST_EFFORT if str(data.get("reliability")) == \
        "best_effort" else ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.TRANSIENT_LOCAL if str(data.get("durability")) == \
        "transient_local" else DurabilityPolicy.VOLATILE
    depth = int(data.get("depth", TRAJECTORY_DEPTH) or TRAJECTORY_DEPTH)
    return QoSProfile(history=history, depth=depth, reliability=reliability,
                      durability=durability, liveliness=LivelinessPolicy.AUTOMATIC)
