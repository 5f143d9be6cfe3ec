"""What the statistics node writes into its bag, besides the CDR it receives.

`BagRecording` is the recorder's side of the statistics node (a mixin of
`StatisticsNode`, which holds the writer, the lock and the parameters):
each received message is written unchanged, under its resolved topic, with
the offered QoS and type hash of its publishers; TF is derived:
- every recorded Odometry becomes a /tf message `comet -> meteoroid_<id>`
  (its pose and stamp), converted at the CDR level
  (`bags.transforms.odometry_tf_message`);
- the comet frame: where the recorder records a host's comet state
  (meteorot/comet_state), each state becomes a /tf `<its frame> -> comet`
  (the comet centre, axes parallel to the host's frame); otherwise the bag
  starts with one latched /tf_static `parent_frame -> comet` at the origin.
A host's own topics (`host_topics`, of the types `host_topic_types` names)
are recorded as they arrive.
"""

from __future__ import annotations

import dataclasses
import importlib
import time

from meteorot_ros.bags.transforms import decode_tf_message, encode_tf_message, odometry_tf_message
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import qos as qos_mod

__all__ = ["BagRecording", "comet_frame_tf", "host_topic_types", "odometry_tf_message"]


def host_topic_types(topics, type_names) -> dict:
    """{topic: message class} of `host_topics` and their `host_topic_types`
    (`<package>/msg/<Type>`; ValueError naming a type that is not installed)."""
    out = {}
    for topic, type_name in zip(topics, type_names):
        package, _, name = type_name.partition("/msg/")
        try:
            out[topic] = getattr(importlib.import_module(f"{package}.msg"), name)
        except (ImportError, AttributeError):
            raise ValueError(f"parameter statistics.host_topic_types: {type_name!r} (of "
                             f"{topic}) is not an installed message type") from None
    return out


class BagRecording:
    """The recorder's writes (mixed into StatisticsNode; call with its lock held)."""

    def _message_type(self, topic: str):
        """The message class of a resolved topic: a host topic's own, else the interface's."""
        return self._types.get(topic) or conv.topic_type(topic)

    def _add_bag_topic(self, topic: str):
        from meteorot_ros.bags import message_definitions
        from meteorot_ros.bags.qos import qos_profiles_yaml
        msgtype = conv.type_name(self._message_type(topic))
        profiles = []
        type_hash = ""
        for info in self.get_publishers_info_by_topic(topic):
            profiles.append(info.qos_profile)
            type_hash = type_hash or str(getattr(info, "topic_type_hash", "") or "")
        if topic == self.summary_topic or not profiles:
            profiles = profiles or [qos_mod.publisher_qos(topic)]
        if not type_hash.startswith("RIHS01_"):
            type_hash = message_definitions.type_hash(msgtype)
        self._writer.add_topic(topic, msgtype, qos_profiles_yaml(profiles), type_hash)
        self._bag_topics.add(topic)

    def _record(self, topic: str, data: bytes, log_ns: int, publish_ns: int):
        if self._writer is None or self.closed:
            return
        from meteorot_ros.bags.errors import BagWriteError
        try:
            if topic not in self._bag_topics:
                self._add_bag_topic(topic)
            self._writer.write(topic, data, log_ns, publish_ns)
        except BagWriteError as exc:
            self._recording_failed(exc)

    def _add_tf_topics(self, log_ns: int, publish_ns: int) -> None:
        """/tf and /tf_static in the bag, before the first transform; /tf_static
        holds `parent_frame -> comet` unless a comet state gives the comet frame."""
        from meteorot_ros.bags.qos import qos_profiles_yaml
        from meteorot_ros.bags.transforms import TF_MESSAGE, TF_QOS, TF_STATIC_QOS
        from meteorot_ros.ros.sim_time import SIM_EPOCH_NS
        self._writer.add_topic(conv.TOPIC_TF_STATIC, TF_MESSAGE,
                               qos_profiles_yaml([TF_STATIC_QOS]))
        if not self._comet_frame_from_state:
            static = conv.static_transform(self.params["parent_frame"], SIM_EPOCH_NS)
            self._writer.write(conv.TOPIC_TF_STATIC, encode_tf_message([static]),
                               log_ns, publish_ns)
        self._writer.add_topic(conv.TOPIC_TF, TF_MESSAGE, qos_profiles_yaml([TF_QOS]))
        self._bag_topics.update((conv.TOPIC_TF, conv.TOPIC_TF_STATIC))

    def _record_tf(self, tf_cdr_of, data, log_ns: int, publish_ns: int):
        """The bag's /tf message `tf_cdr_of(data)` (and /tf_static before the first)."""
        if self._writer is None or self.closed:
            return
        from meteorot_ros.bags.errors import BagWriteError
        try:
            if conv.TOPIC_TF not in self._bag_topics:
                self._add_tf_topics(log_ns, publish_ns)
            self._writer.write(conv.TOPIC_TF, tf_cdr_of(data), log_ns, publish_ns)
        except BagWriteError as exc:
            self._recording_failed(exc)

    def _recording_failed(self, exc):
        """A write failed (a full disk): the writer has closed its file; stop
        recording, say so in one line; the node then stops (status 1)."""
        self.write_error = exc
        self.closed = True
        self.get_logger().error(str(exc))

    def _sim_log_time(self, topic: str, stamp_ns: int | None, *, clock: bool = True) -> int:
        """The log time of a message on `topic` in simulation time: the node
        clock (clock=False: the stamp alone), but at least the message's own
        stamp, never 0, and not before the last one of the topic. (Call with
        the lock held.)"""
        now = self.get_clock().now().nanoseconds if clock or not stamp_ns else 0
        log_ns = max(now, stamp_ns or 0, self._last_log.get(topic, 0))
        if log_ns <= 0:
            # no /clock yet and nothing stamped: the latest sim time seen anywhere
            log_ns = max(self._last_log.values(), default=0) or time.time_ns()
        self._last_log[topic] = log_ns
        return log_ns


def comet_frame_tf(comet_state_cdr) -> bytes:
    """The TFMessage CDR `<state frame> -> comet` of a comet state's Odometry
    CDR: its position, unrotated (the comet frame's axes are the host's)."""
    (transform,) = decode_tf_message(odometry_tf_message(comet_state_cdr))
    return encode_tf_message([dataclasses.replace(transform, child=conv.COMET_FRAME,
                                                  rotation=(0.0, 0.0, 0.0, 1.0))])
