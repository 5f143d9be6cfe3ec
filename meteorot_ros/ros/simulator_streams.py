"""How the simulator node publishes: messages of flights, ticks, completion, health.

`SimulatorStreams` is the publishing half of `SimulatorNode` (its
`pubs`, `published`, `params`, `limiter` and `clock` are the node's): one
meteoroid's release (InertiaStamped), each sample (Odometry, /tf,
WrenchStamped), each tick's swarm, its end (final state), the viewers'
scene (a MarkerArray on meteorot/marker, `markers.MarkerScene`: the nucleus,
each mesh from its flight's first sample to its end), the population_complete
marker, and the /diagnostics report. `RateLimiter` caps the trajectory
messages per wall second (max_publish_rate).
"""

from __future__ import annotations

import math
import threading
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import parameters
from meteorot_ros.ros import qos as qos_mod
from meteorot_ros.ros import swarm
from meteorot_ros.ros.emitter import NO_TICK
from meteorot_ros.ros.markers import MarkerScene
from meteorot_ros.ros.population_member import MemberBody, MemberResult
from meteorot_ros.ros.sim_time import SIM_EPOCH_NS


class RateLimiter:
    """Wall-clock token bucket: at most `rate` events per second on average."""

    def __init__(self, rate: float, burst: float = 50.0):
        self.rate = float(rate)
        self.burst = float(burst)
        self._tokens = self.burst
        self._last = time.monotonic()

    def take(self, n: int = 1, stop: threading.Event | None = None):
        while True:
            now = time.monotonic()
            self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
            self._last = now
            if self._tokens >= n:
                self._tokens -= n
                return
            wait = (n - self._tokens) / self.rate
            if stop is not None and stop.wait(min(wait, 0.1)):
                return
            elif stop is None:
                time.sleep(min(wait, 0.1))



class SimulatorStreams:
    """The publishing methods of SimulatorNode (a mixin of the node)."""

    marker_scene = None                 # MarkerScene while the marker stream is open

    def _open_markers(self, values) -> list:
        """The marker topic to open ([] with `markers` false); a fresh scene."""
        if not values["markers"]:
            self.marker_scene = None
            return []
        self.marker_scene = MarkerScene(parameters.comet(values).radius,
                                        float(values["mesh_display_scale"]))
        return [conv.TOPIC_MARKER]

    def _publish_scene(self, stamp_ns: int, stop) -> None:
        """The viewers' scene, where it changed (or was never sent)."""
        scene = self.marker_scene
        if scene is not None and conv.TOPIC_MARKER in self.pubs and scene.pending():
            self.limiter.take(1, stop)
            self._publish(conv.TOPIC_MARKER, scene.array(stamp_ns))

    def _publish(self, topic, msg, stop=None):
        """Publish; on a KEEP_ALL stream whose history is full, wait and retry.

        A reliable KEEP_ALL writer whose subscribers have not acknowledged
        its history yet refuses a sample ("cannot publish data") after a short
        block: that is back-pressure, never a reason to lose a final state.
        """
        deadline = None
        while True:
            try:
                self.pubs[topic].publish(msg)
                break
            except RCLError:
                if not qos_mod.is_lossless(topic):
                    raise
                now = time.monotonic()
                deadline = deadline or now + float(self.params["ack_timeout"])
                if now > deadline:
                    raise
                self.backpressure_waits += 1
                if stop is not None and stop.wait(0.05):
                    raise InterruptedError(f"stopped while {topic} was full")
                elif stop is None:
                    time.sleep(0.05)
        self.published[topic] += 1

    def _stamp_now(self) -> int:
        return self._last_stamp if self._last_stamp is not None else SIM_EPOCH_NS

    def _publish_release(self, flight, shift_ns: int, stop) -> None:
        body = MemberBody(flight.result)
        stamp = (flight.release_ns + shift_ns) * 1e-9
        msg = conv.body_to_inertia(body, flight.meteoroid_id, stamp)
        msg.header.stamp = conv.stamp_from_ns(flight.release_ns + shift_ns)
        self._publish(conv.TOPIC_INERTIA, msg, stop)

    def _flush_swarm(self, up_to_tick, shift_ns: int) -> None:
        """Publish the swarm of the collected tick once every sample of it is out."""
        if self._swarm_rows and self._swarm_tick <= up_to_tick:
            if conv.TOPIC_SWARM in self.pubs:
                self._publish(conv.TOPIC_SWARM, swarm.swarm_cloud(self._swarm_tick + shift_ns,
                                                                 self._swarm_rows))
            self._swarm_rows = []

    def _publish_sample(self, flight, k: int, stamp_ns: int, clock: bool, stop,
                        tick=None) -> tuple:
        """Odometry, /tf and wrench of sample k (the first one also puts the
        meteoroid's mesh into the viewers' scene); returns its swarm row."""
        result, mid = flight.result, flight.meteoroid_id
        sample = result.samples[k]
        if flight.release is None:
            flight.release = conv.release_quaternion(result.state)
        release = flight.release
        self.limiter.take(2 + int(clock), stop)
        stamp = conv.stamp_from_ns(stamp_ns)
        if clock:
            self._publish(conv.TOPIC_CLOCK, conv.Clock(clock=stamp))
        odometry = conv.sample_to_odometry(sample, mid, 0.0, release)
        odometry.header.stamp = stamp
        self._publish(conv.TOPIC_ODOMETRY, odometry)
        if self.tf_pubs:
            self.tf_pubs[conv.TOPIC_TF].publish(
                conv.tf_message([conv.odometry_transform(odometry)]))
        wrench = conv.sample_to_wrench(sample, mid, 0.0)
        wrench.header.stamp = stamp
        self._publish(conv.TOPIC_WRENCH, wrench)
        if k == 0 and self.marker_scene is not None and conv.TOPIC_MARKER in self.pubs:
            self.marker_scene.add(mid, result.mesh, stamp_ns)
            flight.marked = True
        offset = (int(flight.stamps[k]) - tick) * 1e-9 if tick is not None else 0.0
        return swarm.swarm_row(odometry, sample, offset)

    def _publish_end(self, flight, stamp_ns: int, clock_now: bool, stop) -> None:
        state = flight.result.state
        if flight.marked and self.marker_scene is not None:   # it has left the domain
            self.marker_scene.end(flight.meteoroid_id, stamp_ns)
        if clock_now:
            self._publish(conv.TOPIC_CLOCK, conv.Clock(clock=conv.stamp_from_ns(stamp_ns)))
        msg = conv.final_state_to_msg(state, stamp_ns * 1e-9)
        msg.header.stamp = conv.stamp_from_ns(stamp_ns)
        self._publish(conv.TOPIC_FINAL_STATE, msg, stop)

    def publish_member(self, result: MemberResult, offset: float, stop=None) -> float:
        """Publish one meteoroid's streams at once, released at sim time `offset`
        (a batch run's flight; bench/soak.py); returns the sim time it ended."""
        from meteorot_ros.ros.emitter import Schedule
        schedule = Schedule(sample_interval=float(self.params["sample_interval"]),
                            release_rate=0.0, max_in_flight=1, aligned=False,
                            origin_ns=int(round(offset * 1e9)), seed=0, configuration=0,
                            first_index=0)
        self._flight_of(schedule, result)
        while (group := schedule.pop_due(math.inf)) is not None:
            self._publish_group(schedule, group, None, 0, stop)
        return self.sim_time

    def _flight_of(self, schedule, result, earliest=None, at=None):
        return schedule.release(result.state.meteoroid_id, result.index, result,
                                result.samples.times if conv.TOPIC_ODOMETRY
                                in self.pubs else [], result.state.flight_time,
                                earliest_ns=earliest, at_ns=at)


    def _publish_group(self, schedule, group, now, shift_ns, stop) -> None:
        stamp, samples, ends = group
        published = stamp + shift_ns
        clock = conv.TOPIC_CLOCK in self.pubs and self.params["clock_mode"] == "batch"
        for flight, k in samples:
            if k == 0:                          # released now: its inertia first
                self._publish_release(flight, shift_ns, stop)
            tick = int(flight.ticks[k])
            tick = None if tick == NO_TICK else tick
            if tick is not None and tick > self._swarm_tick:
                self._flush_swarm(tick - 1, shift_ns)
            row = self._publish_sample(flight, k, published, clock, stop, tick)
            if tick is not None:
                self._swarm_tick = tick
                self._swarm_rows.append(row)
        if not self.schedule_aligned:
            self._flush_swarm(stamp, shift_ns)  # batch: one meteoroid, its own ticks
        for flight in ends:
            if len(flight.stamps) == 0:         # no trajectory streams: released and ended
                self._publish_release(flight, shift_ns, stop)
            self._publish_end(flight, published, clock and conv.TOPIC_ODOMETRY not in self.pubs,
                              stop)
            schedule.finish(flight)
            done, count = self.progress
            self.progress = (done + 1, count)
            state = flight.result.state
            self.get_logger().info(
                f"meteoroid {state.meteoroid_id}: {state.outcome}, "
                f"f = {state.spin_frequency:.4g} Hz, v = {state.ejection_velocity:.4g} m/s "
                f"[{done + 1}/{count or 'no end'}]")
        self._publish_scene(published, stop)    # after the group's samples and ends
        if now is not None and samples:
            self.lateness_max_ns = max(self.lateness_max_ns, now - stamp)
            if stamp + self.clock.late_after_ns() < now:
                self.late_samples += len(samples)
        self._last_stamp = stamp
        self.sim_time = published * 1e-9

    # --- the population -------------------------------------------------------------

    def publish_complete(self, first: int, count: int, end_time: float) -> None:
        published = {t: n for t, n in self.published.items() if t != conv.TOPIC_SWARM}
        published[conv.TOPIC_FINAL_STATE] += 1          # the marker itself
        # counted under the resolved names (namespace, remappings): the names
        # the recorder subscribes to and the bag records
        published = {self.pubs[topic].topic_name: n for topic, n in published.items()}
        from meteorot_ros.population.config import ID_STRIDE
        done = conv.PopulationComplete(
            source=self.get_fully_qualified_name(), seed=int(self.params["seed"]),
            first_index=first, count=count, published=published, end_time=end_time,
            first_id=int(self.params["configuration"]) * ID_STRIDE + first)
        self._publish(conv.TOPIC_FINAL_STATE, conv.population_complete_msg(done))
        self.wait_for_acks()

    def wait_for_acks(self) -> bool:
        """Block until every reliable subscriber acknowledged every message."""
        timeout = float(self.params["ack_timeout"])
        deadline = time.monotonic() + timeout
        ok = True
        for topic, pub in self.pubs.items():
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=left)):
                self.get_logger().warning(f"{topic}: not every message acknowledged "
                                          f"within {timeout} s")
                ok = False
        return ok

    # --- diagnostics ----------------------------------------------------------------

    def diagnostics(self) -> dict:
        """The node's health as /diagnostics reports it (also for tests)."""
        wall = time.monotonic()
        sim = self.sim_time
        achieved = 0.0
        if self._rtf_mark is not None and wall > self._rtf_mark[0]:
            achieved = (sim - self._rtf_mark[1]) / (wall - self._rtf_mark[0])
        self._rtf_mark = (wall, sim)
        schedule = self.schedule
        in_flight = 0
        if schedule is not None and self._last_stamp is not None:
            in_flight = schedule.in_flight_at(self._last_stamp)
        return {"state": self.lifecycle_state, "clock_mode": self.params["clock_mode"],
                "sim_time": f"{sim:.3f}", "real_time_factor_achieved": f"{achieved:.4g}",
                "in_flight": in_flight, "released": schedule.released if schedule else 0,
                "finished": schedule.finished if schedule else 0,
                "late_samples": self.late_samples,
                "lateness_max_s": f"{self.lateness_max_ns * 1e-9:.4g}",
                "backpressure_waits": self.backpressure_waits,
                "emitting": self.emitting}

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        values = self.diagnostics()
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if values["late_samples"] else DiagnosticStatus.OK,
            name=f"meteorot: {self.get_fully_qualified_name()}",
            message=f"{values['state']}, {values['in_flight']} in flight"
                    + (f", {values['late_samples']} late samples"
                       if values["late_samples"] else ""),
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = conv.DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(msg)


