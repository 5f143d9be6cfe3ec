"""Bag replay onto the graph with the original timing (and /clock).

`BagPlayer` republishes every recorded message as its CDR bytes (no
decoding), on publishers that offer the QoS recorded in the bag's metadata
(so final states are again reliable + transient-local), spacing them by
their recorded log times divided by `rate`. The bag's own /clock messages
(sim time) are replayed like any other topic, so nodes with use_sim_time
follow the replayed simulation; a bag recorded without /clock gets one
generated from the header stamps of its messages (`clock_from_stamps`).
The bag's /tf and /tf_static (tf2_msgs/TFMessage) are replayed where tf2_msgs
is importable and otherwise left out (`skipped`), unless asked for by name.
"""

from __future__ import annotations

import threading
import time

import yaml
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import qos as qos_mod


def _offered_qos(info, topic):
    try:
        profiles = yaml.safe_load(info.offered_qos_profiles or "") or []
    except yaml.YAMLError:
        profiles = []
    if profiles and isinstance(profiles, list) and isinstance(profiles[0], dict):
        return qos_mod.profile_from_dict(profiles[0])
    return qos_mod.publisher_qos(topic)


class BagPlayer(Node):
    def __init__(self, bag, *, rate: float = 1.0, topics=None, clock: bool = True,
                 node_name: str = "meteorot_replay", allow_incomplete: bool = False,
                 **kwargs):
        super().__init__(node_name, **kwargs)
        from meteorot_ros.bags.reader import bag_info
        if not rate > 0.0:
            raise ValueError(f"--rate must be positive, got {rate!r}")
        self.bag = bag
        self.rate = float(rate)
        self.allow_incomplete = allow_incomplete
        self.info = bag_info(bag, allow_incomplete=allow_incomplete)
        wanted = set(topics) if topics else set(self.info.topics)
        unknown = wanted - set(self.info.topics)
        if unknown:
            raise ValueError(f"topic(s) not in the bag: {', '.join(sorted(unknown))}")
        clocks = {t for t in self.info.topics if conv.interface_name(t) == conv.TOPIC_CLOCK}
        if not clock:
            wanted -= clocks
        self.skipped = [] if topics else sorted(
            t for t in wanted if not _importable(self.info.topics[t].msgtype))
        wanted -= set(self.skipped)
        self.topics = sorted(wanted)
        self.clock_from_stamps = clock and not clocks
        self.pubs = {}
        for topic in self.topics:
            info = self.info.topics[topic]
            msg_class = conv.message_class(info.msgtype)
            self.pubs[topic] = self.create_publisher(msg_class, topic, _offered_qos(info, topic))
        if self.clock_from_stamps:
            self.pubs[conv.TOPIC_CLOCK] = self.create_publisher(
                conv.Clock, conv.TOPIC_CLOCK, qos_mod.clock_qos())
        self.published = {topic: 0 for topic in self.pubs}
        self.done = threading.Event()

    def wait_for_subscribers(self, count: int, timeout: float, topics=None) -> bool:
        deadline = time.monotonic() + timeout
        topics = topics or [t for t in self.pubs if t != conv.TOPIC_CLOCK]
        while time.monotonic() < deadline:
            if all(self.pubs[t].get_subscription_count() >= count for t in topics):
                return True
            time.sleep(0.02)
        return False

    def play(self, stop: threading.Event | None = None) -> dict:
        """Publish the bag once, in recorded order and timing; the counts per topic."""
        from meteorot_ros.bags.reader import read_bag
        stop = stop or threading.Event()
        start_wall = None
        first_log = None
        last_clock = None
        try:
            for record in read_bag(self.bag, topics=self.topics,
                                   allow_incomplete=self.allow_incomplete):
                if stop.is_set():
                    break
                if first_log is None:
                    first_log, start_wall = record.log_time_ns, time.monotonic()
                due = start_wall + (record.log_time_ns - first_log) * 1e-9 / self.rate
                delay = due - time.monotonic()
                if delay > 0 and stop.wait(delay):
                    break
                if self.clock_from_stamps:
                    stamp = _header_stamp(record)
                    if stamp is not None and (last_clock is None or stamp > last_clock):
                        self.pubs[conv.TOPIC_CLOCK].publish(
                            serialize_message(conv.Clock(clock=conv.stamp_from_ns(stamp))))
                        self.published[conv.TOPIC_CLOCK] += 1
                        last_clock = stamp
                self.pubs[record.topic].publish(record.data)
                self.published[record.topic] += 1
        finally:
            self.done.set()
        return dict(self.published)

    def wait_for_acks(self, timeout: float = 30.0) -> bool:
        import rclpy.duration
        ok = True
        for pub in self.pubs.values():
            ok &= pub.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout))
        return ok


def _importable(msgtype: str) -> bool:
    """Whether this Python has the message package of `msgtype` (tf2_msgs may lack)."""
    try:
        conv.message_class(msgtype)
    except (ImportError, AttributeError):
        return False
    return True


def _header_stamp(record):
    """Header stamp [ns] of a recorded message that has a header (else None)."""
    if conv.interface_name(record.topic) == conv.TOPIC_CLOCK:
        return None
    try:
        msg = deserialize_message(record.data, conv.message_class(record.msgtype))
    except Exception:
        return None
    header = getattr(msg, "header", None)
    return conv.stamp_to_ns(header.stamp) if header is not None else None
