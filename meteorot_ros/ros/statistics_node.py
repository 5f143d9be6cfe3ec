"""The `statistics` node: aggregator and recorder, a managed (lifecycle) node.

It subscribes to every stream of the simulator(s) with raw (CDR) callbacks,
writes each message unchanged into a rosbag2-layout MCAP bag
(`meteorot_ros.bags.writer.BagWriter`), decodes the final states through
`conversions`, keeps them per configuration and publishes the population
statistics (`meteorot_ros.population.summaries`) on /meteorot/summary as results
arrive, plus a final one when the population is complete. Its own summaries
are written into the bag too, and so is TF (`bag_recording`): every Odometry
it records becomes a /tf message (comet -> meteoroid_<id>, the Odometry's
pose and stamp), and the bag starts with one latched /tf_static
(`parent_frame` -> comet) unless it records a host's comet state, whose
frame -> comet each state gives; as tf2_msgs/TFMessage CDR written by
`bags.transforms` (tf2_msgs itself is not needed). A host's own streams
(`host_topics`) are recorded as they arrive. Each subscription takes the
messages queued behind the first in one executor turn
(`draining_subscription`): what lets it record thousands a second.

Lifecycle (docs/reference/ros-interface.md, "Co-simulation"; `rclpy.lifecycle`, with
the standard statistics/change_state, get_state, get_available_transitions
services):
- construction only declares the parameters (a kind or range that rclpy
  refuses is a ValueError, as before); nothing is checked, opened or
  subscribed yet;
- configure: every parameter is checked (`parameters.check_statistics`); a
  refusal logs its one-line reason, keeps it in `configure_error`, and the
  node stays unconfigured. Then the bag is created (`bag_path`), and the
  summary publisher, the subscriptions and the completion timer;
- activate: recording and aggregating start. While the node is configured
  but not active, arriving messages are dropped and counted
  (`dropped_inactive`, logged once per inactive period). A manager activates
  the recorder before the simulator: transient-local final states that a
  configured-but-inactive recorder receives are dropped like the others;
- deactivate: nothing is recorded; the bag stays open;
- cleanup: the bag is closed, the subscriptions, timer and publisher are
  destroyed; a new configure starts a new recording (its `bag_path` must
  not exist); shutdown closes the bag too.
`autostart` (default true): `main` configures and activates the node at
start (`runtime.autostart`), so `ros2 run` and `meteorot run` do the whole job.

Bag times: without use_sim_time, a message's log time is its DDS reception
time and its publish time the source timestamp (wall time). With
use_sim_time true, log and publish time are on the simulation axis, as
`ros2 bag record --use-sim-time` writes them: the node clock (which follows
/clock), but never 0 and never earlier than the header stamp of the message
it logs (taken from the CDR bytes; a /clock message logs its own value), and
non-decreasing per topic. The summaries are logged at their own stamp.

Completion: each simulator ends its final-state stream with a
`population_complete` status that carries how many messages it published on
each topic. When `shards` such markers have arrived and the recorder holds
that many messages of every topic, the population is complete: the node
publishes the final summary, closes the bag and (with `exit_when_complete`)
ends. SIGINT and SIGTERM close the bag cleanly too.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import deserialize_message, serialize_message

from meteorot_ros.population.summaries import summarize, write_summary_file
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import parameters
from meteorot_ros.ros import qos as qos_mod
from meteorot_ros.ros import runtime
from meteorot_ros.ros.bag_recording import (BagRecording, comet_frame_tf, host_topic_types,
                                            odometry_tf_message)
from meteorot_ros.ros.cdr_stamp import cdr_stamp_ns, leading_stamp_ns
from meteorot_ros.ros.draining_subscription import create_draining_subscription

NODE_NAME = "statistics"


# the parameters, declared from the ROS-free specification (ros/parameters.py):
# name -> (default, ParameterDescriptor)
PARAMETERS = parameters.declarations(NODE_NAME)

# seconds the process keeps serving after the shutdown transition (the reply
# to the change_state request) before it ends
FINALIZED_LINGER = 1.0

class StatisticsNode(LifecycleNode, BagRecording):
    def __init__(self, *, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        runtime.refuse_invalid_transitions(self)
        self.params = parameters.declare(self, PARAMETERS)
        self._lock = threading.RLock()
        self.configure_error = None     # the one-line reason of the last refused configure
        self.dropped_inactive = 0       # messages that arrived while configured, not active
        self._active = False
        self._drop_logged = False
        self._subs = []
        self._timer = None
        self.summary_pub = None
        self.summary_topic = self.resolve_topic_name(conv.TOPIC_SUMMARY)
        self._writer = None
        self._stamped = {}              # resolved topic -> whether its CDR starts with a stamp
        self._types = {}                # resolved host topic -> its message class
        self._comet_frame_from_state = False
        self._reset()
        self.closed = False

    def _reset(self):
        """The state of one recording (a fresh one at each configure)."""
        self.final_states = {}          # (source-independent) meteoroid_id -> FinalState
        self.duplicates = 0
        self.markers = {}               # source -> PopulationComplete
        self.summaries_published = 0
        self.last_summary = None
        if not hasattr(self, "complete"):
            self.complete = threading.Event()
        self.complete.clear()
        self._dirty = False
        self._latest_stamp = 0.0            # sim time of the latest final state
        self._markers_complete_at = None
        self._last_summary_time = 0.0
        self.write_error = None         # the BagWriteError that stopped the recording
        self._bag_topics = set()
        self.counts = {}
        self._last_log = {}             # topic -> last log time written (sim time)
        self._sim_time = False

    # --- lifecycle -------------------------------------------------------------

    @property
    def lifecycle_state(self) -> str:
        """The label of the current lifecycle state ('unconfigured', 'active', ...)."""
        return self._state_machine.current_state[1]

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self.configure_error = None
            values = {name: self.get_parameter(name).value for name in PARAMETERS}
            try:
                parameters.check_statistics(values)
            except ValueError as exc:
                return self._refuse_configure(str(exc))
            self._reset()
            self.params = values
            # log times on the simulation axis: read at configure, like the rest
            self._sim_time = bool(self.get_parameter("use_sim_time").value)
            bag_path = values["bag_path"]
            try:
                if bag_path:
                    from meteorot_ros.bags.writer import BagWriter
                    self._writer = BagWriter(bag_path)
                self._create_entities(values)
            except (ValueError, OSError) as exc:
                self._release()
                return self._refuse_configure(f"parameter statistics.bag_path: {exc}"
                                              if isinstance(exc, OSError) else str(exc))
            except Exception:
                self._release()
                self.configure_error = traceback.format_exc().strip().splitlines()[-1]
                self.get_logger().error(traceback.format_exc())
                return TransitionCallbackReturn.ERROR
            self.closed = False
            self._drop_logged = False
            self.get_logger().info(
                f"recording {', '.join(self.counts)} into {bag_path or '(no bag)'}"
                f"{' (log times: simulation time)' if self._sim_time else ''}; "
                f"waiting for {values['shards']} simulator(s)")
            return TransitionCallbackReturn.SUCCESS

    def _refuse_configure(self, reason: str) -> TransitionCallbackReturn:
        self.configure_error = reason
        self.get_logger().error(reason)
        return TransitionCallbackReturn.FAILURE

    def _create_entities(self, values):
        self.summary_pub = self.create_publisher(
            conv.DiagnosticArray, conv.TOPIC_SUMMARY, qos_mod.summary_qos())
        # the topics as resolved in this node's namespace (and remappings):
        # what is counted and what the bag records
        self.summary_topic = self.summary_pub.topic_name
        self._stamped = {self.summary_topic: True}
        for topic in values["topics"]:
            resolved = self.resolve_topic_name(topic)
            self.counts[resolved] = 0
            self._stamped[resolved] = leading_stamp_ns(conv.topic_type(topic))
        # a host's comet state gives the bag's comet frame (else parent_frame -> comet)
        self._comet_frame_from_state = conv.TOPIC_COMET_STATE in [
            conv.interface_name(t) for t in values["topics"]]
        self._types = {}
        for topic, msg_class in host_topic_types(values["host_topics"],
                                                    values["host_topic_types"]).items():
            resolved = self.resolve_topic_name(topic)
            self.counts[resolved] = 0
            self._types[resolved] = msg_class
            self._stamped[resolved] = leading_stamp_ns(msg_class)
        # the completion / summary timer runs on the steady clock: with
        # use_sim_time the node clock follows /clock, which stops with the last
        # simulator message, and a timer on it would never fire again
        self._timer = self.create_timer(0.1, self._tick,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _release(self):
        """Close the bag and destroy what configure created."""
        self._active = False
        self.close_bag()
        self._writer = None
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self.summary_pub is not None:
            self.destroy_publisher(self.summary_pub)
            self.summary_pub = None

    def _subscribe(self):
        """The subscriptions, at the first activate: a simulator that waits for
        its subscribers (wait_for_subscribers) does not start before the
        recorder records, so nothing is dropped between configure and activate."""
        topics = [*self.params["topics"],
                  *self.params["host_topics"]]
        for topic in topics:
            resolved = self.resolve_topic_name(topic)
            self._subs.append(create_draining_subscription(
                self, self._message_type(resolved), topic, self._make_callback(resolved),
                qos_mod.recorder_qos(resolved), raw=True))

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            if not self._subs:
                self._subscribe()
            self._active = True
        self.get_logger().info("active: recording" + (
            f" ({self.dropped_inactive} messages dropped while inactive so far)"
            if self.dropped_inactive else ""))
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self._active = False
            self._drop_logged = False
        self.get_logger().info("inactive: nothing is recorded until activate"
                               + (" (the bag stays open)" if self._writer is not None
                                  and not self.closed else ""))
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            had_bag = self._writer is not None
            self._release()
        self.get_logger().info("cleaned up" + (": bag closed" if had_bag else ""))
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self._release()
        return TransitionCallbackReturn.SUCCESS

    def _drop_inactive(self, topic: str):
        self.dropped_inactive += 1
        if not self._drop_logged:
            self._drop_logged = True
            self.get_logger().warning(
                f"not active ({self.lifecycle_state}): dropping what arrives "
                f"(first on {topic}; counted in dropped_inactive)")

    def _make_callback(self, topic):
        is_clock = conv.interface_name(topic) == conv.TOPIC_CLOCK
        is_odometry = conv.interface_name(topic) == conv.TOPIC_ODOMETRY
        is_final_state = conv.interface_name(topic) == conv.TOPIC_FINAL_STATE
        is_comet_state = conv.interface_name(topic) == conv.TOPIC_COMET_STATE

        # two required arguments: rclpy then hands over the MessageInfo
        # (source and reception timestamps) with the CDR bytes
        def callback(data, info):
            with self._lock:
                if self.closed:
                    return
                if not self._active:
                    self._drop_inactive(topic)
                    return
                if self._sim_time:
                    stamp = cdr_stamp_ns(data) if self._stamped.get(topic) else None
                    # a /clock message logs its own value
                    log_ns = self._sim_log_time(topic, stamp, clock=not is_clock)
                    publish_ns = log_ns
                else:
                    now = time.time_ns()
                    log_ns = int(info.get("received_timestamp") or now) if info else now
                    publish_ns = (int(info.get("source_timestamp") or log_ns) if info
                                  else log_ns)
                    log_ns, publish_ns = log_ns or now, publish_ns or now
                self._record(topic, bytes(data), log_ns, publish_ns)
                if is_odometry:
                    self._record_tf(odometry_tf_message, data, log_ns, publish_ns)
                elif is_comet_state:
                    self._record_tf(comet_frame_tf, data, log_ns, publish_ns)
                self.counts[topic] = self.counts.get(topic, 0) + 1
                if is_final_state:
                    self._on_final_state(deserialize_message(data, conv.DiagnosticArray))
        return callback

    def _on_final_state(self, msg):
        if conv.is_population_complete(msg):
            done = conv.population_complete_from_msg(msg)
            self.markers[done.source] = done
            self.get_logger().info(
                f"population complete from {done.source}: {done.count} meteoroids "
                f"(ids {done.first_index}..{done.first_index + done.count - 1})")
            return
        state = conv.final_state_from_msg(msg)
        self._latest_stamp = max(self._latest_stamp, conv.stamp_to_seconds(msg.header.stamp))
        if state.meteoroid_id in self.final_states:
            self.duplicates += 1
        self.final_states[state.meteoroid_id] = state
        self._dirty = True

    # --- completion and summaries ---------------------------------------------------

    def expected_counts(self) -> dict:
        expected = {}
        for done in self.markers.values():
            for topic, n in done.published.items():
                expected[topic] = expected.get(topic, 0) + n
        return expected

    def missing(self) -> dict:
        """topic -> messages announced by the markers but not received (yet)."""
        expected = self.expected_counts()
        return {topic: n - self.counts.get(topic, 0) for topic, n in expected.items()
                if topic in self.counts and self.counts.get(topic, 0) < n}

    def _all_ids_present(self) -> bool:
        return all(i in self.final_states for done in self.markers.values()
                   for i in done.meteoroid_ids)

    def _tick(self):
        with self._lock:
            if self.closed or not self._active:
                return
            now = time.monotonic()
            if len(self.markers) >= self.params["shards"]:
                if self._markers_complete_at is None:
                    self._markers_complete_at = now
                drained = not self.missing() and self._all_ids_present()
                if drained or now - self._markers_complete_at > self.params["drain_timeout"]:
                    if not drained:
                        self.get_logger().warning(
                            f"population complete but messages missing after "
                            f"{self.params['drain_timeout']} s: {self.missing()}")
                    self.finish()
                    return
            period = self.get_parameter("summary_period").value
            if self._dirty and now - self._last_summary_time >= period:
                self._publish_summary(complete=False)

    def _sim_now(self) -> float:
        """Sim time of the summary: the latest final state (or marker) seen."""
        ends = [done.end_time for done in self.markers.values()]
        return max([self._latest_stamp, *ends])

    def _publish_summary(self, *, complete: bool):
        states = list(self.final_states.values())
        summaries = summarize(states, n_bootstrap=self.params["n_bootstrap"],
                              seed=self.params["bootstrap_seed"])
        stamp = self._sim_now()
        msg = conv.summary_to_msg(summaries, stamp, complete=complete)
        if self.summary_pub is not None:
            self.summary_pub.publish(msg)
        if self._sim_time:
            # at its own stamp: the sim time of the latest result it holds
            now = self._sim_log_time(self.summary_topic, conv.stamp_to_ns(msg.header.stamp),
                                     clock=False)
        else:
            now = time.time_ns()
        self._record(self.summary_topic, serialize_message(msg), now, now)
        self.summaries_published += 1
        self.last_summary = summaries
        self._dirty = False
        self._last_summary_time = time.monotonic()
        return summaries

    def finish(self):
        """Publish the final summary, close the bag, signal completion."""
        with self._lock:
            if self.closed:
                return
            summaries = self._publish_summary(complete=True)
            self.close_bag()
            if self.write_error is not None:
                return                  # not complete: the bag lacks what failed
            path = self.params["summary_file"]
            if path:
                write_summary_file(path, summaries, counts=self.counts,
                                   expected=self.expected_counts(),
                                   meteoroids=len(self.final_states))
            self.get_logger().info(
                f"population complete: {len(self.final_states)} final states, "
                f"recorded {sum(self.counts.values())} messages")
            self.complete.set()

    def close_bag(self):
        from meteorot_ros.bags.errors import BagWriteError
        with self._lock:
            if self._writer is not None and not self.closed:
                try:
                    self._writer.close()
                except BagWriteError as exc:
                    self._recording_failed(exc)
            self.closed = True


def main(args=None):
    def run(node, stop):
        try:
            # a failed recording (full disk) also ends the loop, with status 1;
            # so does the lifecycle's shutdown transition (status 0)
            runtime.spin(node, stop, until=lambda: node.write_error is not None or (
                node.complete.is_set() and node.params["exit_when_complete"]) or
                node.lifecycle_state == "finalized")
            if node.lifecycle_state == "finalized" and node.write_error is None:
                # the shutdown transition ends the process, once the reply to
                # the change_state request that asked for it has gone out
                runtime.linger(node, stop, FINALIZED_LINGER)
                node.get_logger().info("finalized (shutdown transition): exiting")
                return 0
            if not node.complete.is_set():
                node.get_logger().info("stopped before the population was complete; "
                                       "closing the bag")
                return 0 if stop.is_set() else 1
            return 0
        finally:
            node.close_bag()
    return runtime.node_main(NODE_NAME, StatisticsNode, run, args, start=runtime.autostart)


if __name__ == "__main__":
    sys.exit(main())
