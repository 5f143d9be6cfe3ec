"""The `simulator` node: a managed meteoroid emitter (docs/reference/ros-interface.md).

A lifecycle node. configure checks every parameter with the one
specification (`ros/parameters.py`), loads the shapes and starts the
integrators (`integrator_feed`: meteoroid i of the population from (seed,
configuration, i) alone, by the campaign's own code, so shards and
`meteorot campaign` fly the same meteoroids); activate starts the emitter
loop (`_run`, its own thread); deactivate holds it, every flight in flight
keeping its state; cleanup and shutdown stop it and the integrators.
`autostart` (default) does configure and activate at start.

The loop releases meteoroids on the `emitter.Schedule` (one after another,
or at seeded Poisson times so that flights overlap; `set_emitting` and
`release_one` services) and publishes each sample once the clock
(`sim_clock`: batch, paced or follow) has reached it, through the
publishing half of the node (`simulator_streams`): InertiaStamped at
release, Odometry, /tf and WrenchStamped per sample, a Marker every
`marker_every` samples and its DELETE at the end, the final state, one
meteorot/swarm cloud per tick, /clock (batch: per sample; paced: at
clock_rate), /diagnostics; after the last meteoroid a population_complete
status with the messages published per topic, then it waits until every
reliable subscriber has acknowledged everything.
"""


from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import parameters
from meteorot_ros.ros import qos as qos_mod
from meteorot_ros.ros import runtime
from meteorot_ros.ros.integrator_feed import IntegratorFeed
from meteorot_ros.ros.population_member import (  # noqa: F401  (the node's API)
    MemberBody, MemberResult, SampleTrack, campaign_config, integrate_member, member_context,
    validate)
from meteorot_ros.ros.sim_clock import SimClock
from meteorot_ros.ros.sim_time import SIM_EPOCH_NS, SIM_EPOCH_S
from meteorot_ros.ros.simulator_streams import RateLimiter, SimulatorStreams

NODE_NAME = "simulator"


# the parameters, declared from the ROS-free specification (ros/parameters.py):
# name -> (default, ParameterDescriptor)
PARAMETERS = parameters.declarations(NODE_NAME)


class SimulatorNode(SimulatorStreams, LifecycleNode):
    """The managed `simulator` node (docs/reference/ros-interface.md, "Co-simulation")."""

    def __init__(self, *, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self.params = parameters.declare(self, PARAMETERS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        runtime.refuse_invalid_transitions(self)
        self.configure_error = None
        self.lifecycle_state = "unconfigured"
        self.pubs, self.published, self.tf_pubs = {}, {}, {}
        self.backpressure_waits = 0
        self.late_samples = 0
        self.lateness_max_ns = 0                # the most the clock was past a stamp sent
        self.limiter = RateLimiter(self.params["max_publish_rate"])
        self.done = threading.Event()
        self.error = None
        self.progress = (0, int(self.params["count"]))
        self.sim_time = SIM_EPOCH_S
        self._meteorot_services, self._meteorot_timers = [], []
        self._active = threading.Event()
        self._idle = threading.Event()          # the loop publishes nothing now
        self._idle.set()
        self._stop = threading.Event()
        self._loop = self.feed = None
        self.comet_input = None                 # a host's comet state (comet_state_source topic)
        self._lock = threading.RLock()
        self._returned = deque()                # withdrawn results, released first
        self._forced = deque()                  # release_one: the clock's now at the call
        self._withdraw = threading.Event()
        self._withdrawn = threading.Event()
        self.schedule = None
        self.clock = None
        self.emitting = True
        self._next_index = 0
        self._last_stamp = None
        self._rtf_mark = None
        self._swarm_tick = -1                   # the tick whose swarm is being collected
        self._swarm_rows = []
        self.schedule_aligned = False

    # --- lifecycle ------------------------------------------------------------------

    def _current_values(self) -> dict:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values["use_sim_time"] = bool(self.get_parameter("use_sim_time").value)
        return values

    def on_configure(self, state):
        values = self._current_values()
        try:
            validate(values)
            try:
                member_context(values)            # shapes, gas model, orbit: refuse them now
            except (ValueError, OSError) as exc:
                raise ValueError(f"parameters shape_sets / shapes_directory / shape: "
                                 f"{exc}") from None
        except ValueError as exc:
            self.configure_error = str(exc)
            self.get_logger().error(f"configure refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        self.params = values
        self._open_streams(values)
        self.clock = SimClock(self, values["clock_mode"], values)
        self.schedule = None
        self.emitting = True
        self._next_index = int(values["first_index"])
        self._stop = threading.Event()
        self._returned.clear()
        self._forced.clear()
        self.done.clear()
        self.error = None
        self.progress = (0, int(values["count"]))
        # the integrator processes are started and warm (the first meteoroid is
        # integrated) before configure returns, so that an activated clock does
        # not begin with the processes' start-up as lateness
        heliocentric = None
        if self.comet_input is not None:        # each integration waits for a comet state
            stop, comet_input = self._stop, self.comet_input
            heliocentric = lambda: comet_input.wait_for_state(stop)  # noqa: E731
        self.feed = IntegratorFeed(values, self._stop, heliocentric)
        if self.comet_input is None or self.comet_input.latest is not None:
            self.feed.wait_ready(timeout=600.0)
        self.lifecycle_state = "inactive"
        self.get_logger().info(
            f"configured: {values['gas_model']}, {values['interaction']}, "
            f"D = {values['size']} m, seed {values['seed']}, clock_mode {values['clock_mode']}")
        return TransitionCallbackReturn.SUCCESS

    def _open_streams(self, values) -> None:
        depth = int(values["trajectory_depth"])
        topics = [conv.TOPIC_FINAL_STATE, conv.TOPIC_INERTIA]
        if values["sample_interval"] > 0.0:
            topics += [conv.TOPIC_ODOMETRY, conv.TOPIC_WRENCH, conv.TOPIC_SWARM]
            topics += self._open_markers(values)
        if values["publish_clock"] and values["clock_mode"] != "follow":
            topics.append(conv.TOPIC_CLOCK)
        self.pubs = {topic: self.create_publisher(conv.TOPIC_TYPES[topic], topic,
                                                  qos_mod.publisher_qos(topic, depth))
                     for topic in topics}
        self.published = {topic: 0 for topic in topics}
        self.tf_pubs = self._tf_publishers(values) if values["sample_interval"] > 0.0 else {}
        if values["comet_state_source"] == "topic":
            from meteorot_ros.ros.comet_state import CometStateInput
            self.comet_input = CometStateInput(self, on_state=self._comet_frame_at)
        self.diagnostics_pub = self.create_publisher(
            conv.DiagnosticArray, conv.TOPIC_DIAGNOSTICS,
            qos_mod.publisher_qos(conv.TOPIC_DIAGNOSTICS))
        from std_srvs.srv import SetBool, Trigger
        self._meteorot_services = [
            self.create_service(SetBool, f"{self.get_name()}/set_emitting", self._set_emitting),
            self.create_service(Trigger, f"{self.get_name()}/release_one", self._release_one)]
        self._meteorot_timers = []
        if values["diagnostics_period"] > 0.0:
            self._meteorot_timers.append(self.create_timer(
                float(values["diagnostics_period"]), self._publish_diagnostics,
                clock=Clock(clock_type=ClockType.STEADY_TIME)))

    def _close_streams(self) -> None:
        for timer in self._meteorot_timers:
            self.destroy_timer(timer)
        for service in self._meteorot_services:
            self.destroy_service(service)
        for pub in [*self.pubs.values(), *self.tf_pubs.values()]:
            self.destroy_publisher(pub)
        if getattr(self, "diagnostics_pub", None) is not None:
            self.destroy_publisher(self.diagnostics_pub)
            self.diagnostics_pub = None
        if self.comet_input is not None:
            self.comet_input.destroy()
            self.comet_input = None
        self._meteorot_timers, self._meteorot_services, self.pubs, self.tf_pubs = [], [], {}, {}

    def on_activate(self, state):
        if self._loop is None or not self._loop.is_alive():
            if self.done.is_set():
                return TransitionCallbackReturn.SUCCESS      # the population is complete
            self._loop = runtime.start_worker(self._run, name="population", quiet=True)
        self.clock.resume()
        self.lifecycle_state = "active"
        self._idle.clear()
        self._active.set()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        self._active.clear()
        self._idle.wait(timeout=10.0)           # nothing is published once this returns
        self.clock.pause()
        self.lifecycle_state = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        self._stop.set()
        self._active.clear()
        if self._loop is not None and self._loop is not threading.current_thread():
            self._loop.join(timeout=10.0)
        if self.feed is not None:
            self.feed.join(timeout=10.0)
        self._loop = self.feed = None
        self._close_streams()

    def on_cleanup(self, state):
        self._teardown()
        self.lifecycle_state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self._teardown()
        self.lifecycle_state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def _tf_publishers(self, values) -> dict:
        """/tf and /tf_static publishers (QoS of tf2_ros) where tf2_msgs exists.

        Not counted in population_complete: the recorder does not subscribe
        to them, it derives the bag's /tf from the Odometry it records."""
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            return {}
        from meteorot_ros.bags.transforms import TF_QOS, TF_STATIC_QOS
        pubs = {conv.TOPIC_TF: self.create_publisher(
                    TFMessage, conv.TOPIC_TF, qos_mod.profile_from_dict(TF_QOS)),
                conv.TOPIC_TF_STATIC: self.create_publisher(
                    TFMessage, conv.TOPIC_TF_STATIC, qos_mod.profile_from_dict(TF_STATIC_QOS))}
        if values["publish_comet_frame"] and values["comet_state_source"] == "orbit":
            pubs[conv.TOPIC_TF_STATIC].publish(conv.tf_message(
                [conv.static_transform(values["parent_frame"], SIM_EPOCH_NS)]))
        return pubs

    def _comet_frame_at(self, msg) -> None:
        """/tf `<the state's frame> -> comet` at a host's comet state (live, where
        tf2_msgs exists, unless publish_comet_frame is false)."""
        if conv.TOPIC_TF in self.tf_pubs and self.params["publish_comet_frame"]:
            p = msg.pose.pose.position
            self.tf_pubs[conv.TOPIC_TF].publish(conv.tf_message([conv.Transform(
                conv.stamp_to_ns(msg.header.stamp), msg.header.frame_id, conv.COMET_FRAME,
                (p.x, p.y, p.z), (0.0, 0.0, 0.0, 1.0))]))

    def diagnostics(self) -> dict:
        values = super().diagnostics()
        if self.comet_input is not None:
            values.update(self.comet_input.diagnostics())
        return values

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == "max_publish_rate":
                if not (p.value > 0.0):
                    return SetParametersResult(successful=False,
                                               reason="max_publish_rate must be > 0")
                self.limiter.rate = float(p.value)
            elif p.name == "real_time_factor":
                if not (p.value > 0.0):
                    return SetParametersResult(successful=False,
                                               reason="real_time_factor must be > 0")
                if self.clock is not None:
                    self.clock.set_factor(float(p.value))
        return SetParametersResult(successful=True)

    # --- services -------------------------------------------------------------------

    def _set_emitting(self, request, response):
        with self._lock:
            was = self.emitting
            self.emitting = bool(request.data)
            if was and not self.emitting:
                self._withdrawn.clear()
                self._withdraw.set()
            elif self.emitting and not was and self.schedule is not None:
                now = self.clock.now_ns()
                self.schedule.restart_poisson(now if now is not None else self._stamp_now())
        if was and not self.emitting and self._active.is_set():
            self._withdrawn.wait(timeout=5.0)   # no new id is published after the answer
        response.success = True
        response.message = f"emitting {'on' if self.emitting else 'off'}"
        return response

    def _release_one(self, request, response):
        from meteorot_ros.population.config import ID_STRIDE
        with self._lock:
            count = int(self.params["count"])
            index = self._next_index + len(self._forced)
            end = int(self.params["first_index"]) + count
            if self.lifecycle_state != "active" or (count > 0 and index >= end):
                response.success = False
                response.message = ("not active" if self.lifecycle_state != "active" else
                                    f"all {count} meteoroids are released")
                return response
            now = self.clock.now_ns() if self.clock is not None else None
            self._forced.append(now if now is not None else self._stamp_now())
        response.success = True
        response.message = str(int(self.params["configuration"]) * ID_STRIDE + index)
        return response

    # --- publishing -----------------------------------------------------------------

    def wait_for_subscribers(self, stop=None) -> None:
        """Wait for `wait_for_subscribers` subscribers of the final-state stream."""
        wanted = int(self.params["wait_for_subscribers"])
        if wanted <= 0:
            return
        deadline = time.monotonic() + float(self.params["subscriber_timeout"])
        pub = self.pubs[conv.TOPIC_FINAL_STATE]
        while pub.get_subscription_count() < wanted:
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"waited {self.params['subscriber_timeout']} s for {wanted} "
                    f"subscriber(s) of {pub.topic_name} (parameter wait_for_subscribers); "
                    f"matched: {pub.get_subscription_count()}")
            if stop is not None and stop.wait(0.02):
                raise InterruptedError("stopped while waiting for subscribers")
            if stop is None:
                time.sleep(0.02)

    def _next_result(self):
        """The next meteoroid's MemberResult if integrated by now, else None."""
        return self._returned[0] if self._returned else self.feed.peek()

    def _take_result(self):
        if self._returned:
            return self._returned.popleft()
        self._next_index += 1
        return self.feed.take()

    def _plan(self, now, horizon) -> float:
        """Release whatever is due by `horizon`; returns the horizon to publish to
        (before a release whose meteoroid is not integrated yet)."""
        schedule = self.schedule
        count, first = int(self.params["count"]), int(self.params["first_index"])
        while not self._stop.is_set():
            with self._lock:
                forced = self._forced[0] if self._forced else None
                emitting = self.emitting
            exhausted = count > 0 and self._next_index >= first + count and not self._returned
            if forced is not None:
                at = max(forced, self._stamp_now())
            elif emitting and not exhausted:
                at = None
                due = schedule.next_release_ns(now)
                # planned one tick ahead of the publishing horizon: a release
                # never waits for the clock to pass its own stamp
                if due > horizon + schedule.interval_ns:
                    return horizon
            else:
                return horizon
            result = self._next_result()
            if result is None:                  # the integrators are behind the clock
                due_at = at if at is not None else schedule.next_release_ns(now)
                if self.comet_input is not None:
                    self.comet_input.hold(due_at)
                return min(horizon, due_at - 1)
            was_returned = bool(self._returned)
            result = self._take_result()
            if was_returned:
                self._next_index += 1
            self._flight_of(schedule, result, earliest=now, at=at)
            if forced is not None:
                with self._lock:
                    self._forced.popleft()
        return horizon

    def _complete(self) -> bool:
        count, first = int(self.params["count"]), int(self.params["first_index"])
        return (count > 0 and self._next_index >= first + count and not self._returned
                and not self._forced and not self.schedule.flights)

    def _run(self) -> None:
        """The emitter loop: releases, due samples, completion (its own thread)."""
        stop = self._stop
        try:
            self.wait_for_subscribers(stop)
            first, count = int(self.params["first_index"]), int(self.params["count"])
            self.get_logger().info(
                f"simulating meteoroids {first}..{first + count - 1 if count else 'no end'} "
                f"({self.params['gas_model']}, {self.params['interaction']}, "
                f"D = {self.params['size']} m, seed {self.params['seed']}, "
                f"clock_mode {self.params['clock_mode']}, release_rate "
                f"{self.params['release_rate']})")
            while not stop.is_set():
                if not self._active.is_set():
                    self._idle.set()
                    self._active.wait(0.05)
                    continue
                self._idle.clear()
                if not self._active.is_set():
                    continue
                if self.schedule is None:
                    origin = self.clock.origin_ns()
                    if origin is None:          # follow: no host /clock yet
                        stop.wait(0.01)
                        continue
                    from meteorot_ros.ros.emitter import Schedule
                    p = self.params
                    self.schedule = Schedule(
                        sample_interval=float(p["sample_interval"]),
                        release_rate=float(p["release_rate"]),
                        max_in_flight=int(p["max_in_flight"]),
                        aligned=p["clock_mode"] != "batch" or float(p["release_rate"]) > 0,
                        origin_ns=origin, seed=int(p["seed"]),
                        configuration=int(p["configuration"]), first_index=first)
                    self.schedule_aligned = self.schedule.aligned
                    self._swarm_tick, self._swarm_rows = -1, []
                if self._withdraw.is_set():
                    with self._lock:
                        back = self.schedule.withdraw_unpublished()
                        for flight in reversed(back):
                            self._returned.appendleft(flight.result)
                        self._next_index -= len(back)
                        self._withdraw.clear()
                        self._withdrawn.set()
                if self.clock.tick_due() and conv.TOPIC_CLOCK in self.pubs:
                    self._publish(conv.TOPIC_CLOCK, conv.Clock(
                        clock=conv.stamp_from_ns(self.clock.now_ns())))
                now = self.clock.now_ns()
                horizon = self._plan(now, self.clock.horizon_ns(now))
                if self.schedule.aligned and self._swarm_rows:
                    # every sample of a tick lies within one sample_interval after it
                    next_stamp = self.schedule.next_stamp()
                    window_end = self._swarm_tick + self.schedule.interval_ns
                    # once every sample of the tick is out, and no release can still
                    # fall on it (the clock is past it, or the next is later)
                    if (next_stamp is None or next_stamp >= window_end) and (
                            horizon >= window_end
                            or self.schedule.next_release_ns() > self._swarm_tick):
                        self._flush_swarm(self._swarm_tick, self.clock.shift_ns)
                group = self.schedule.pop_due(horizon)
                if group is not None:
                    self._publish_group(self.schedule, group, now, self.clock.shift_ns, stop)
                    continue
                if self._complete():
                    self._flush_swarm(math.inf, self.clock.shift_ns)
                    if self.clock.mode == "batch" or now is None or \
                            now >= (self._last_stamp or 0):
                        self.publish_complete(first, count, self.sim_time)
                        break
                stop.wait(0.002 if self.clock.mode != "batch" else 0.01)
        except BaseException as exc:
            self.error = exc
            if not isinstance(exc, InterruptedError):
                self.get_logger().error(f"the population stopped: {exc}")
            raise
        finally:
            self._idle.set()
            self.done.set()

    def run_population(self, stop: threading.Event | None = None) -> None:
        """Configure and activate (where not yet), then wait until the population
        is complete or `stop` is set: the whole job in one call (`meteorot run
        --composed`). A refused configure is a ValueError with its reason."""
        if self.lifecycle_state == "unconfigured":
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                self.error = ValueError(self.configure_error or "configure failed")
                self.done.set()
                raise self.error
        if self.lifecycle_state == "inactive":
            self.trigger_activate()
        while not self.done.wait(0.1):
            if stop is not None and stop.is_set():
                self._stop.set()
        if self.error is not None:
            raise self.error


def main(args=None):
    def run(node, stop):
        # ends when the population is complete (exit_when_done) or a manager
        # shut the node down
        runtime.spin(node, stop, until=lambda: node.lifecycle_state == "finalized" or (
            node.done.is_set() and node.params["exit_when_done"]))
        if node.lifecycle_state in ("active", "inactive"):
            node._teardown()
        if node.error is not None and not isinstance(node.error, InterruptedError):
            print(f"{NODE_NAME}: error: {node.error}", file=sys.stderr)
            return 1
        return 0
    return runtime.node_main(NODE_NAME, SimulatorNode, run, args, start=runtime.autostart)


if __name__ == "__main__":
    sys.exit(main())
