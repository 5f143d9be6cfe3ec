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

import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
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


@dataclass
class MemberResult:
    """One integrated meteoroid, as the publisher needs it."""

    index: int
    state: object                       # FinalState
    samples: list                       # TrajectorySample, sample_interval apart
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
    samples = []
    interval = float(params["sample_interval"])
    flight = ctx.fly(ctx.configurations[0], int(params["configuration"]), int(index),
                     sample_interval=interval if interval > 0.0 else None,
                     on_sample=samples.append if interval > 0.0 else None)
    body = flight.body
    mesh = conv.decimate_mesh(body.vertices, body.faces, int(params["marker_triangles"]))
    return MemberResult(index=int(index), state=flight.state, samples=samples,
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


class SimulatorNode(Node):
    def __init__(self, *, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        values = parameters.declare(self, PARAMETERS)
        validate(values)
        try:
            _context(values)                # shapes, gas model, orbit: refuse them now
        except (ValueError, OSError) as exc:
            raise ValueError(f"parameters shape_sets / shapes_directory / shape: {exc}") \
                from None
        self.params = values
        self.add_on_set_parameters_callback(self._on_set_parameters)
        depth = int(values["trajectory_depth"])
        self.pubs = {}
        topics = [conv.TOPIC_FINAL_STATE, conv.TOPIC_INERTIA]
        if values["sample_interval"] > 0.0:
            topics += [conv.TOPIC_ODOMETRY, conv.TOPIC_WRENCH]
            if values["marker_every"] > 0:
                topics.append(conv.TOPIC_MARKER)
        if values["publish_clock"]:
            topics.append(conv.TOPIC_CLOCK)
        for topic in topics:
            self.pubs[topic] = self.create_publisher(conv.TOPIC_TYPES[topic], topic,
                                                     qos_mod.publisher_qos(topic, depth))
        self.published = {topic: 0 for topic in topics}
        self.tf_pubs = self._tf_publishers(values) if values["sample_interval"] > 0.0 else {}
        self.backpressure_waits = 0
        self.limiter = RateLimiter(values["max_publish_rate"])
        self.done = threading.Event()
        self.error = None
        self.progress = (0, int(values["count"]))
        self.sim_time = SIM_EPOCH_S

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
        return SetParametersResult(successful=True)

    # --- publishing ---------------------------------------------------------------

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

    def publish_member(self, result: MemberResult, offset: float, stop=None) -> float:
        """Publish one meteoroid's streams; returns the sim time its flight ended."""
        mid = result.state.meteoroid_id
        body = _Body(result)
        self._publish(conv.TOPIC_INERTIA, conv.body_to_inertia(body, mid, offset), stop)
        marker_every = int(self.params["marker_every"])
        traj = conv.TOPIC_ODOMETRY in self.pubs
        clock = conv.TOPIC_CLOCK in self.pubs
        release = conv.release_quaternion(result.state)
        marked = False
        for k, sample in enumerate(result.samples if traj else ()):
            if stop is not None and stop.is_set():
                break
            with_marker = marker_every > 0 and k % marker_every == 0
            self.limiter.take(2 + int(clock) + int(with_marker), stop)
            t = offset + sample.t
            if clock:
                self._publish(conv.TOPIC_CLOCK, conv.clock_msg(t))
            odometry = conv.sample_to_odometry(sample, mid, offset, release)
            self._publish(conv.TOPIC_ODOMETRY, odometry)
            if self.tf_pubs:
                self.tf_pubs[conv.TOPIC_TF].publish(
                    conv.tf_message([conv.odometry_transform(odometry)]))
            self._publish(conv.TOPIC_WRENCH, conv.sample_to_wrench(sample, mid, offset))
            if with_marker:
                pose = conv.published_pose(sample.position, sample.attitude, release)
                self._publish(conv.TOPIC_MARKER, conv.body_to_marker(
                    body, mid, t, *pose, mesh=result.mesh))
                marked = True
        flight = result.state.flight_time
        end = offset + (flight if math.isfinite(flight) and flight > 0.0 else 0.0)
        if marked:                      # it has left the domain: take its marker away
            self.limiter.take(1, stop)
            self._publish(conv.TOPIC_MARKER, conv.marker_delete(mid, end))
        if clock and not traj:
            self._publish(conv.TOPIC_CLOCK, conv.clock_msg(end))
        self._publish(conv.TOPIC_FINAL_STATE, conv.final_state_to_msg(result.state, end), stop)
        self.sim_time = end
        return end

    def wait_for_subscribers(self, stop=None) -> None:
        wanted = int(self.params["wait_for_subscribers"])
        if wanted <= 0:
            return
        deadline = time.monotonic() + float(self.params["subscriber_timeout"])
        while True:
            counts = {t: p.get_subscription_count() for t, p in self.pubs.items()
                      if t != conv.TOPIC_CLOCK}
            if all(n >= wanted for n in counts.values()):
                return
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"waited {self.params['subscriber_timeout']} s for {wanted} "
                    f"subscriber(s) (parameter wait_for_subscribers); matched: {counts}")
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

    def run_population(self, stop: threading.Event | None = None) -> None:
        """Integrate and publish the whole population, then the marker."""
        stop = stop or threading.Event()
        try:
            first, count = int(self.params["first_index"]), int(self.params["count"])
            self.wait_for_subscribers(stop)
            self.get_logger().info(
                f"simulating meteoroids {first}..{first + count - 1} "
                f"({self.params['gas_model']}, {self.params['interaction']}, "
                f"D = {self.params['size']} m, seed {self.params['seed']})")
            offset = SIM_EPOCH_S                # the first release (never stamp 0)
            done = 0
            for result in self.results(range(first, first + count)):
                if stop.is_set():
                    break
                offset = self.publish_member(result, offset, stop)
                done += 1
                self.progress = (done, count)
                self.get_logger().info(
                    f"meteoroid {result.state.meteoroid_id}: {result.state.outcome}, "
                    f"f = {result.state.spin_frequency:.4g} Hz, "
                    f"v = {result.state.ejection_velocity:.4g} m/s [{done}/{count}]")
            if not stop.is_set():
                self.publish_complete(first, count, offset)
        except BaseException as exc:
            self.error = exc
            raise
        finally:
            self.done.set()

    def publish_complete(self, first: int, count: int, end_time: float) -> None:
        published = dict(self.published)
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


def main(args=None):
    def run(node, stop):
        worker = runtime.start_worker(node.run_population, stop, name="population",
                                      quiet=True)
        runtime.spin(node, stop,
                     until=lambda: node.done.is_set() and node.params["exit_when_done"])
        worker.join(timeout=5.0)
        if node.error is not None and not isinstance(node.error, InterruptedError):
            print(f"{NODE_NAME}: error: {node.error}", file=sys.stderr)
            return 1
        return 0
    return runtime.node_main(NODE_NAME, SimulatorNode, run, args)


if __name__ == "__main__":
    sys.exit(main())
