"""The `simulator` node: integrates a population of ejections and streams it.

Parameters (declared with descriptors, read-only where a change mid-run
makes no sense, loaded from config/simulator.yaml) pick the configuration
(gas model, interaction, size, comet, shapes), the population (size `count`,
`first_index`, campaign `seed`) and the streams (`sample_interval` of
simulation time between trajectory samples, `max_publish_rate`). Meteoroid
i of the population is derived from (seed, configuration, i) alone, by the
campaign's own code (`campaign_config` makes the population a one-configuration
campaign, `integrate_member` flies it with `population.meteoroid.WorkerContext`), so a
population split into shards over several simulators -- possibly on other
hosts -- gives the same meteoroids as one simulator.

For each meteoroid, in index order, it publishes (docs/ros-interface.md):
InertiaStamped at release; Odometry, WrenchStamped and /clock every
`sample_interval` s of sim time (plus release and end), a Marker every
`marker_every` samples and a Marker DELETE when the flight ends (the
meteoroid has left the domain); the final state when the flight ends. Poses
are turned onto the meteoroid's release direction (`conversions`). Where
tf2_msgs is importable (a ROS installation) it also publishes /tf
(comet -> meteoroid_<id>, with every Odometry) and, latched, /tf_static
(`parent_frame` -> comet); the recorder writes both into the bag itself. The
first flight starts at sim time `sim_time.SIM_EPOCH_NS`, each later one at
the end of the previous one, so /clock is monotonic. After the last meteoroid, a population_complete status with the
number of messages published per topic, then it waits until every reliable
subscriber has acknowledged everything.
"""

from __future__ import annotations

import itertools
import math
import queue
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy._rclpy_pybind11 import RCLError

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import parameters
from meteorot_ros.ros import qos as qos_mod
from meteorot_ros.ros import runtime
from meteorot_ros.ros.sim_time import SIM_EPOCH_NS, SIM_EPOCH_S

NODE_NAME = "simulator"


# the parameters, declared from the ROS-free specification (ros/parameters.py):
# name -> (default, ParameterDescriptor)
PARAMETERS = parameters.declarations(NODE_NAME)


class SampleTrack:
    """A flight's TrajectorySamples packed into one float64 array (n x 20).

    160 bytes a sample instead of about 1 kB as objects: a 1 cm flight
    sampled at 10 Hz holds about 50,000 samples, and thousands of flights may
    be in flight at once. Indexing gives a TrajectorySample back (the same
    floats, bit for bit)."""

    WIDTH = 20      # t, position 3, velocity 3, attitude 4, angular velocity 3, force 3, torque 3

    def __init__(self):
        self._rows = []
        self.data = np.empty((0, self.WIDTH))

    def append(self, sample) -> None:
        self._rows.append(np.concatenate((
            (sample.t,), sample.position, sample.velocity, sample.attitude,
            sample.angular_velocity, sample.force, sample.torque)))

    def pack(self) -> "SampleTrack":
        if self._rows:
            self.data = np.vstack([self.data, np.array(self._rows)])
            self._rows = []
        return self

    def __len__(self) -> int:
        return len(self.data) + len(self._rows)

    @property
    def times(self):
        return self.pack().data[:, 0]

    def __getitem__(self, k: int):
        from meteorot_ros.physics.ejection import TrajectorySample
        row = self.pack().data[k]
        return TrajectorySample(t=float(row[0]), position=row[1:4], velocity=row[4:7],
                                attitude=row[7:11], angular_velocity=row[11:14],
                                force=row[14:17], torque=row[17:20])

    def __iter__(self):
        return (self[k] for k in range(len(self)))

    def __getstate__(self):
        return {"data": self.pack().data}

    def __setstate__(self, state):
        self._rows, self.data = [], state["data"]


@dataclass
class MemberResult:
    """One integrated meteoroid, as the publisher needs it."""

    index: int
    state: object                       # FinalState
    samples: SampleTrack                # sample_interval apart (plus release and end)
    mass: float
    inertia: tuple
    mesh: tuple                         # decimated (vertices, faces) for the Marker


def validate(values: dict) -> None:
    """Refuse bad values with a message that names the parameter."""
    parameters.check_simulator(values)


# --- the population: meteoroid i from (seed, configuration, i) ----------------------

def _comet(params):
    from meteorot_ros.physics.comet import ENCKE
    return ENCKE


def campaign_config(params: dict):
    """The simulator's population as a one-configuration campaign (population.config).

    The simulator draws and flies meteoroid i with the campaign's own code
    (`population.meteoroid`): from SeedSequence(seed, spawn_key=(configuration,
    i)), shape first (over the shapes of the chosen sets in the campaign's
    order), then attitude, then release. So a simulator, a shard of
    simulators and `meteorot campaign` with the same seed give the same
    meteoroids.
    """
    from meteorot_ros.population.config import CampaignConfig, GasSpec
    return CampaignConfig(
        name="ros_simulator", seed=int(params["seed"]), per_config=int(params["count"]),
        comet=_comet(params), density=float(params["density"]),
        gas_models=(GasSpec(params["gas_model"]),),
        interactions=(params["interaction"],), sizes=(float(params["size"]),),
        shape_sets=tuple(params["shape_sets"]),
        shapes_directory=params["shapes_directory"] or None,
        shadowing=bool(params["shadowing"]), release_measure=params["release_measure"],
        integrator=tuple(sorted(parameters.integrator_settings(params).items())))


def _context(params: dict):
    """This process's WorkerContext of the population (`shape`: one mesh for all)."""
    from meteorot_ros.population.meteoroid import worker_context
    shapes = [("custom", Path(params["shape"]))] if params["shape"] else None
    return worker_context(campaign_config(params), shapes)


def integrate_member(params: dict, index: int) -> MemberResult:
    """Integrate meteoroid `index` of the population (also in a worker process)."""
    ctx = _context(params)
    samples = SampleTrack()
    interval = float(params["sample_interval"])
    flight = ctx.fly(ctx.configurations[0], int(params["configuration"]), int(index),
                     sample_interval=interval if interval > 0.0 else None,
                     on_sample=samples.append if interval > 0.0 else None)
    body = flight.body
    mesh = conv.decimate_mesh(body.vertices, body.faces, int(params["marker_triangles"]))
    return MemberResult(index=int(index), state=flight.state, samples=samples.pack(),
                        mass=float(body.mass), inertia=tuple(float(v) for v in body.inertia),
                        mesh=mesh)


class _Body:
    """The few Body attributes conversions need, rebuilt from a MemberResult."""

    def __init__(self, result: MemberResult):
        self.mass = result.mass
        self.inertia = result.inertia
        self.vertices, self.faces = result.mesh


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


class _Clock:
    """The clock that decides which samples are due, in one of the three modes.

    Internal stamps (the `emitter.Schedule` axis) are published plus
    `shift_ns`: in follow mode the time the host clock ran while the node was
    inactive, so that the meteoroids in flight go on where they stopped.
    `now_ns()` is the clock on the internal axis (None: no clock yet; batch
    has none and publishes everything at once).
    """

    def __init__(self, node, mode: str, params: dict):
        self.node = node
        self.mode = mode
        self.shift_ns = 0
        self.rate = float(params["clock_rate"])
        self.factor = float(params["real_time_factor"])
        look = float(params["lookahead"])
        if look < 0.0:
            look = float(params["sample_interval"]) if mode == "follow" else 0.0
        self.lookahead_ns = int(round(look * 1e9))
        self._base_sim = SIM_EPOCH_NS            # paced: sim time at _base_wall
        self._base_wall = None
        self._next_tick = 0.0
        self._paused_host = None
        self._last_host = None

    # paced --------------------------------------------------------------------
    def set_factor(self, factor: float) -> None:
        if self.mode == "paced" and self._base_wall is not None:
            self._base_sim = self._paced_now()
            self._base_wall = time.monotonic()
        self.factor = float(factor)

    def _paced_now(self) -> int:
        return self._base_sim + int((time.monotonic() - self._base_wall) * self.factor * 1e9)

    def _host_now(self) -> int | None:
        ns = self.node.get_clock().now().nanoseconds
        return ns if ns > 0 else None

    def origin_ns(self) -> int | None:
        """Where the first release goes (None: wait for the host's first /clock)."""
        if self.mode == "follow":
            return self._host_now()
        return SIM_EPOCH_NS

    def resume(self) -> None:
        if self.mode == "paced":
            self._base_wall = time.monotonic()
            self._next_tick = self._base_wall
        elif self.mode == "follow" and self._paused_host is not None:
            now = self._host_now()
            if now is not None:
                self.shift_ns += max(0, now - self._paused_host)
            self._paused_host = None

    def pause(self) -> None:
        if self.mode == "paced" and self._base_wall is not None:
            self._base_sim = self._paced_now()
            self._base_wall = None
        elif self.mode == "follow":
            self._paused_host = self._host_now()

    def now_ns(self) -> int | None:
        if self.mode == "paced":
            return self._paced_now() if self._base_wall is not None else self._base_sim
        if self.mode == "follow":
            host = self._host_now()
            if host is None:
                return None
            if self._last_host is not None and host < self._last_host:
                self.node.get_logger().warning(
                    f"the host clock jumped back from {self._last_host * 1e-9:.3f} s to "
                    f"{host * 1e-9:.3f} s: output holds until it is there again (nothing is "
                    f"published twice or restamped)")
            self._last_host = host if self._last_host is None else max(self._last_host, host)
            return host - self.shift_ns
        return None

    def horizon_ns(self, now: int | None) -> float:
        if self.mode == "batch":
            return math.inf
        if now is None:
            return -math.inf
        if self.mode == "follow":                # never behind a jump back
            now = min(now, self._last_host - self.shift_ns)
        return now + self.lookahead_ns

    def late_after_ns(self) -> int:
        """How far the clock may be past a stamp when its sample goes out, on time:
        paced, one /clock period (the clock reaches a stamp between two ticks);
        follow, nothing (samples go out up to `lookahead` before their stamp)."""
        return int(self.factor / self.rate * 1e9) if self.mode == "paced" else 0

    def tick_due(self) -> bool:
        """paced: time for the next /clock message."""
        if self.mode != "paced" or self._base_wall is None:
            return False
        wall = time.monotonic()
        if wall < self._next_tick:
            return False
        self._next_tick = max(self._next_tick + 1.0 / self.rate, wall - 1.0 / self.rate)
        return True


class SimulatorNode(LifecycleNode):
    """The managed `simulator` node (docs/ros-interface.md, "Co-simulation")."""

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
        self._loop = self._feeder = None
        self._lock = threading.RLock()
        self._results = queue.Queue()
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
                _context(values)            # shapes, gas model, orbit: refuse them now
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
        self.clock = _Clock(self, values["clock_mode"], values)
        self.schedule = None
        self.emitting = True
        self._next_index = int(values["first_index"])
        self._stop = threading.Event()
        self._results = queue.Queue(maxsize=max(8, 4 * int(values["workers"])))
        self._returned.clear()
        self._forced.clear()
        self.done.clear()
        self.error = None
        self.progress = (0, int(values["count"]))
        self._feeder = runtime.start_worker(self._feed, self._stop, self._results,
                                            name="integrators", quiet=True)
        # the integrator processes are started and warm (the first meteoroid is
        # integrated) before configure returns, so that an activated clock does
        # not begin with the processes' start-up as lateness
        deadline = time.monotonic() + 600.0
        while self._results.empty() and self._feeder.is_alive() and \
                time.monotonic() < deadline:
            time.sleep(0.02)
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
            if values["marker_every"] > 0:
                topics.append(conv.TOPIC_MARKER)
        if values["publish_clock"] and values["clock_mode"] != "follow":
            topics.append(conv.TOPIC_CLOCK)
        self.pubs = {topic: self.create_publisher(conv.TOPIC_TYPES[topic], topic,
                                                  qos_mod.publisher_qos(topic, depth))
                     for topic in topics}
        self.published = {topic: 0 for topic in topics}
        self.tf_pubs = self._tf_publishers(values) if values["sample_interval"] > 0.0 else {}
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
        for thread in (self._loop, self._feeder):
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=10.0)
        self._loop = self._feeder = None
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
        pubs[conv.TOPIC_TF_STATIC].publish(conv.tf_message(
            [conv.static_transform(values["parent_frame"], SIM_EPOCH_NS)]))
        return pubs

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
        body = _Body(flight.result)
        stamp = (flight.release_ns + shift_ns) * 1e-9
        msg = conv.body_to_inertia(body, flight.meteoroid_id, stamp)
        msg.header.stamp = conv.stamp_from_ns(flight.release_ns + shift_ns)
        self._publish(conv.TOPIC_INERTIA, msg, stop)

    def _flush_swarm(self, up_to_tick, shift_ns: int) -> None:
        """Publish the swarm of the collected tick once every sample of it is out."""
        if self._swarm_rows and self._swarm_tick <= up_to_tick:
            if conv.TOPIC_SWARM in self.pubs:
                self._publish(conv.TOPIC_SWARM, conv.swarm_cloud(self._swarm_tick + shift_ns,
                                                                 self._swarm_rows))
            self._swarm_rows = []

    def _publish_sample(self, flight, k: int, stamp_ns: int, clock: bool, stop,
                        tick=None) -> tuple:
        """Odometry, /tf, wrench (and a Marker every marker_every) of sample k;
        returns its swarm row."""
        result, mid = flight.result, flight.meteoroid_id
        sample = result.samples[k]
        marker_every = int(self.params["marker_every"])
        with_marker = conv.TOPIC_MARKER in self.pubs and marker_every > 0 \
            and k % marker_every == 0
        if flight.release is None:
            flight.release = conv.release_quaternion(result.state)
        release = flight.release
        self.limiter.take(2 + int(clock) + int(with_marker), stop)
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
        if with_marker:
            pose = conv.published_pose(sample.position, sample.attitude, release)
            marker = conv.body_to_marker(_Body(result), mid, stamp_ns * 1e-9, *pose,
                                         mesh=result.mesh)
            marker.header.stamp = stamp
            self._publish(conv.TOPIC_MARKER, marker)
            flight.marked = True
        offset = (flight.stamps[k] - tick) * 1e-9 if tick is not None else 0.0
        return conv.swarm_row(odometry, sample, offset)

    def _publish_end(self, flight, stamp_ns: int, clock_now: bool, stop) -> None:
        state = flight.result.state
        if flight.marked:                       # it has left the domain: take its marker away
            self.limiter.take(1, stop)
            msg = conv.marker_delete(flight.meteoroid_id, stamp_ns * 1e-9)
            msg.header.stamp = conv.stamp_from_ns(stamp_ns)
            self._publish(conv.TOPIC_MARKER, msg)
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
            tick = flight.ticks[k]
            if tick is not None and tick > self._swarm_tick:
                self._flush_swarm(tick - 1, shift_ns)
            row = self._publish_sample(flight, k, published, clock, stop, tick)
            if tick is not None:
                self._swarm_tick = tick
                self._swarm_rows.append(row)
        if not self.schedule_aligned:
            self._flush_swarm(stamp, shift_ns)  # batch: one meteoroid, its own ticks
        for flight in ends:
            if not flight.stamps:               # no trajectory streams: released and ended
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
        if now is not None and stamp + self.clock.late_after_ns() < now:
            self.late_samples += len(samples)
        self._last_stamp = stamp
        self.sim_time = published * 1e-9

    # --- the population -------------------------------------------------------------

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

    def results(self, indices):
        """MemberResults in index order (a process pool integrates ahead)."""
        workers = int(self.params["workers"])
        if workers <= 1:
            for index in indices:
                yield integrate_member(self.params, index)
            return
        from meteorot_ros.population.executors import bounded_pool
        tasks = ((index, (self.params, index)) for index in indices)
        # spawned workers (never fork a DDS process), integrating ahead but boundedly
        for _, result in bounded_pool(integrate_member, tasks, workers,
                                      in_flight=2 * workers, ordered=True):
            yield result

    def _feed(self, stop, results_queue) -> None:
        """The integrators: MemberResults in index order into `results_queue`."""
        first, count = int(self.params["first_index"]), int(self.params["count"])
        indices = range(first, first + count) if count > 0 else itertools.count(first)
        results = self.results(indices)
        try:
            for result in results:
                while not stop.is_set():
                    try:
                        results_queue.put(result, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
        except BaseException as exc:
            results_queue.put(exc)
            raise
        finally:
            results.close()

    def _next_result(self):
        """The next meteoroid's MemberResult if integrated by now, else None."""
        if self._returned:
            return self._returned[0]
        if not hasattr(self, "_peeked") or self._peeked is None:
            try:
                self._peeked = self._results.get_nowait()
            except queue.Empty:
                return None
        if isinstance(self._peeked, BaseException):
            raise self._peeked
        return self._peeked

    def _take_result(self):
        if self._returned:
            return self._returned.popleft()
        result, self._peeked = self._peeked, None
        self._next_index += 1
        return result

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
                return min(horizon, (at if at is not None else schedule.next_release_ns(now)) - 1)
            was_returned = bool(self._returned)
            result = self._take_result()
            if was_returned:
                self._next_index += 1
            flight = self._flight_of(schedule, result, earliest=now, at=at)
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
            self._peeked = None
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
