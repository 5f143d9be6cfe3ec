"""Co-simulation scenarios: a stand-in host drives real node processes over DDS.

Run by test_cosimulation.py inside the tests' DDS isolation:

    scenario_cosim.py CASE OUT ROCK

CASE is one of `lifecycle`, `refused`, `follow`, `paced`, `emitter`. The
simulator (and, where named, the statistics node) run as separate
processes (`python -m meteorot_ros.ros.simulator_node`); this process is the
host: a lifecycle client that uses only lifecycle_msgs, a /clock publisher,
an observer of every stream. It prints one JSON line of what it measured;
the test judges it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import InertiaStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import SetBool, Trigger

from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import swarm

NS = 1_000_000_000
DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100_000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100_000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def start(module: str, params: dict, log: Path) -> subprocess.Popen:
    command = [sys.executable, "-m", f"meteorot_ros.ros.{module}", "--ros-args"]
    for k, v in params.items():
        command += ["-p", f"{k}:={_value(v)}"]
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT)


def simulator_params(rock: str, **overrides) -> dict:
    params = {"shape": rock, "size": 0.01, "rtol": 1.0e-6, "sample_interval": 60.0,
              "markers": False, "workers": 1, "seed": 7, "wait_for_subscribers": 1,
              "exit_when_done": False}
    params.update(overrides)
    return params


class Host(Node):
    """The observer, lifecycle client and (in follow) the clock of the host."""

    def __init__(self, *, subscribe_wrench=False):
        super().__init__("host")
        self.lock = threading.Lock()
        self.odometry, self.inertia, self.final, self.swarm = [], [], [], []
        self.clocks, self.diagnostics = [], []
        self.host_clock_ns = None           # the last /clock this host published
        self.create_subscription(Odometry, "meteorot/odometry", self._on(self.odometry), DEEP)
        self.create_subscription(InertiaStamped, "meteorot/inertia", self._on(self.inertia),
                                 LATCHED)
        self.create_subscription(DiagnosticArray, "meteorot/final_state",
                                 self._on(self.final), LATCHED)
        self.create_subscription(PointCloud2, "meteorot/swarm", self._on(self.swarm), DEEP)
        self.create_subscription(Clock, "/clock", self._on(self.clocks), DEEP)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on(self.diagnostics),
                                 DEEP)
        if subscribe_wrench:
            from geometry_msgs.msg import WrenchStamped
            self.create_subscription(WrenchStamped, "meteorot/wrench", lambda m: None, DEEP)
        self.clock_pub = None

    def _on(self, store):
        def callback(msg):
            with self.lock:
                store.append((time.monotonic(), self.host_clock_ns, msg))
        return callback

    def traffic_since(self, since: float) -> int:
        with self.lock:
            return sum(1 for store in (self.odometry, self.inertia, self.final, self.swarm)
                       for t, _, _ in store if t > since)

    def call(self, service_type, name, request, timeout=30.0):
        client = self.create_client(service_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise RuntimeError(f"service {name} not there")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done():
                if time.monotonic() > deadline:
                    raise RuntimeError(f"service {name} did not answer")
                time.sleep(0.01)
            return future.result()
        finally:
            self.destroy_client(client)

    def transition(self, node: str, transition_id: int) -> bool:
        request = ChangeState.Request()
        request.transition.id = transition_id
        return bool(self.call(ChangeState, f"/{node}/change_state", request).success)

    def state(self, node: str) -> str:
        return self.call(GetState, f"/{node}/get_state", GetState.Request()).current_state.label


def wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout        # bounds a hang, nothing else
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.02)


def ids_of(store) -> list:
    return [conv.meteoroid_id_of(m) for _, _, m in store]


def final_ids(host) -> list:
    return [conv.final_state_from_msg(m).meteoroid_id for _, _, m in host.final
            if not conv.is_population_complete(m)]


def stop_all(procs) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(2)
    for proc in procs:
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


# --- the cases --------------------------------------------------------------------

def case_lifecycle(host, out: Path, rock: str) -> dict:
    count = 12          # about 26 s of wall clock at this factor: paused mid-population
    sim = simulator_params(rock, autostart=False, clock_mode="paced", real_time_factor=500.0,
                           release_rate=0.002, count=count)
    stats = {"autostart": False, "bag_path": str(out / "bag"), "exit_when_complete": False,
             "n_bootstrap": 50, "use_sim_time": True, "summary_file": str(out / "summary.json")}
    procs = [start("statistics_node", stats, out / "statistics.log"),
             start("simulator_node", sim, out / "simulator.log")]
    report = {"states": {}, "transitions": {}}
    try:
        t0 = time.monotonic()
        wait_until(lambda: all(host.count_publishers(f"/{n}/transition_event") for n in
                               ("simulator", "statistics")), 60, "the nodes")
        for node in ("simulator", "statistics"):
            report["states"][f"{node}.start"] = host.state(node)
        time.sleep(2.0)
        report["traffic_before_configure"] = host.traffic_since(t0)
        for node in ("statistics", "simulator"):
            report["transitions"][f"{node}.configure"] = host.transition(
                node, Transition.TRANSITION_CONFIGURE)
            report["states"][f"{node}.configured"] = host.state(node)
        t1 = time.monotonic()
        time.sleep(2.0)
        report["traffic_while_inactive"] = host.traffic_since(t1)
        for node in ("statistics", "simulator"):
            report["transitions"][f"{node}.activate"] = host.transition(
                node, Transition.TRANSITION_ACTIVATE)
            report["states"][f"{node}.active"] = host.state(node)
        wait_until(lambda: len(host.odometry) >= 30, 60, "30 odometry samples")
        report["transitions"]["simulator.deactivate"] = host.transition(
            "simulator", Transition.TRANSITION_DEACTIVATE)
        paused = time.monotonic()
        report["states"]["simulator.deactivated"] = host.state("simulator")
        time.sleep(2.2)
        report["traffic_while_deactivated"] = host.traffic_since(paused + 0.2)
        report["finals_at_pause"] = len(final_ids(host))
        report["transitions"]["simulator.reactivate"] = host.transition(
            "simulator", Transition.TRANSITION_ACTIVATE)
        wait_until(lambda: len(final_ids(host)) >= count, 120, "every final state")
        wait_until(lambda: any(conv.is_population_complete(m) for _, _, m in host.final),
                   60, "population_complete")
        time.sleep(1.0)
        for node in ("simulator", "statistics"):
            for name, tid in (("deactivate", Transition.TRANSITION_DEACTIVATE),
                              ("cleanup", Transition.TRANSITION_CLEANUP)):
                report["transitions"][f"{node}.{name}"] = host.transition(node, tid)
            report["states"][f"{node}.cleaned"] = host.state(node)
            report["transitions"][f"{node}.shutdown"] = host.transition(
                node, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        report["exits"] = []
        for proc in procs:
            try:
                report["exits"].append(proc.wait(timeout=30))
            except subprocess.TimeoutExpired:
                report["exits"].append(None)
        report["final_ids"] = sorted(final_ids(host))
    finally:
        stop_all(procs)
    # the uninterrupted run of the same population (autostart, as `ros2 run` does)
    reference = out / "reference"
    reference.mkdir()
    ref = [start("statistics_node", {"bag_path": str(reference / "bag"), "n_bootstrap": 0,
                                     "use_sim_time": True}, reference / "statistics.log"),
           start("simulator_node", simulator_params(
               rock, clock_mode="paced", real_time_factor=4000.0, release_rate=0.002,
               count=count, exit_when_done=True), reference / "simulator.log")]
    try:
        report["reference_exits"] = [p.wait(timeout=180) for p in reversed(ref)]
    finally:
        stop_all(ref)
    return report


def case_refused(host, out: Path, rock: str) -> dict:
    procs = [start("simulator_node", simulator_params(rock, autostart=False,
                                                      clock_mode="follow"),
                   out / "simulator.log")]
    try:
        wait_until(lambda: host.count_publishers("/simulator/transition_event"), 60, "node")
        ok = host.transition("simulator", Transition.TRANSITION_CONFIGURE)
        state = host.state("simulator")
    finally:
        stop_all(procs)
    return {"configured": ok, "state": state, "log": (out / "simulator.log").read_text()}


def case_follow(host, out: Path, rock: str) -> dict:
    t0_ns = 5000 * NS
    factor = 100.0                              # host: 1 s of sim time per 10 ms tick
    host.clock_pub = host.create_publisher(Clock, "/clock", 10)
    running = threading.Event()
    running.set()
    done = threading.Event()
    pauses = []

    def clock_loop():
        now = t0_ns
        while not done.is_set():
            if running.is_set():
                now += int(0.01 * factor * NS)
            with host.lock:
                host.host_clock_ns = now
            host.clock_pub.publish(Clock(clock=conv.stamp_from_ns(now)))
            time.sleep(0.01)

    ticker = threading.Thread(target=clock_loop, daemon=True)
    ticker.start()
    sim = simulator_params(rock, clock_mode="follow", use_sim_time=True, release_rate=0.01,
                           count=200, workers=2)
    stats = {"bag_path": str(out / "bag"), "n_bootstrap": 0, "use_sim_time": True,
             "exit_when_complete": False}
    procs = [start("statistics_node", stats, out / "statistics.log"),
             start("simulator_node", sim, out / "simulator.log")]
    report = {}
    try:
        wait_until(lambda: len(host.odometry) >= 20, 60, "odometry")
        time.sleep(8.0)
        report["clock_publishers"] = host.count_publishers("/clock")
        running.clear()
        time.sleep(0.2)
        with host.lock:
            stopped_at = host.host_clock_ns
        pause_start = time.monotonic()
        time.sleep(3.0)
        pauses.append((pause_start, time.monotonic(), stopped_at))
        running.set()
        time.sleep(8.0)
        report["clock_publishers_end"] = host.count_publishers("/clock")
    finally:
        stop_all(procs[1:])                     # the simulator, then the recorder
        stop_all(procs[:1])
        done.set()
    # the follow-mode bag replayed onto this graph, the host's clock gone: the
    # only /clock is the bag's (its log times are sim time: --rate 100)
    ticker.join(timeout=5)
    host.destroy_publisher(host.clock_pub)
    with host.lock:
        clocks_before = len(host.clocks)
    replay = subprocess.Popen([sys.executable, "-m", "meteorot_ros.cli", "replay",
                               str(out / "bag"), "--rate", "100", "--wait-for-subscribers", "0"],
                              stdout=(out / "replay.log").open("w"), stderr=subprocess.STDOUT)
    publishers = []
    while replay.poll() is None and len(publishers) < 3000:
        publishers.append(host.count_publishers("/clock"))
        time.sleep(0.01)
    replay.wait(timeout=120)
    with host.lock:
        report["replayed_clocks"] = len(host.clocks) - clocks_before
    report["replay_status"] = replay.returncode
    report["replay_clock_publishers"] = sorted(set(publishers))
    lookahead = int(60 * NS)
    with host.lock:
        odometry = [(t, c, conv.meteoroid_id_of(m), conv.stamp_to_ns(m.header.stamp))
                    for t, c, m in host.odometry]
    report["samples"] = len(odometry)
    report["min_stamp_s"] = min(s for _, _, _, s in odometry) / NS
    report["max_ahead_s"] = max(s - c for _, c, _, s in odometry) / NS
    report["lookahead_s"] = lookahead / NS
    start_p, end_p, stopped = pauses[0]
    report["during_pause_beyond"] = sum(1 for t, _, _, s in odometry
                                        if start_p <= t <= end_p and s > stopped + lookahead)
    per_id = {}
    for _, _, mid, s in odometry:
        per_id.setdefault(mid, []).append(s)
    gaps = [b - a for stamps in per_id.values() for a, b in zip(sorted(stamps),
                                                                  sorted(stamps)[1:])]
    report["meteoroids"] = len(per_id)
    report["largest_gap_s"] = max(gaps) / NS
    report["bag"] = str(out / "bag")
    return report


def case_paced(host, out: Path, rock: str) -> dict:
    report = {}
    for factor in (1.0, 1000.0):
        with host.lock:
            host.clocks.clear()
        sim = simulator_params(rock, clock_mode="paced", real_time_factor=factor,
                               clock_rate=50.0, count=0, release_rate=0.001,
                               wait_for_subscribers=0)
        procs = [start("simulator_node", sim, out / f"simulator-{factor:g}.log")]
        try:
            wait_until(lambda: len(host.clocks) >= 5, 60, "/clock")
            time.sleep(20.0)
        finally:
            stop_all(procs)
        with host.lock:
            clocks = [(t, conv.stamp_to_ns(m.clock)) for t, _, m in host.clocks][2:]
        wall = clocks[-1][0] - clocks[0][0]
        report[f"{factor:g}"] = {"messages": len(clocks), "wall_s": wall,
                                 "clock_rate": (len(clocks) - 1) / wall,
                                 "factor": (clocks[-1][1] - clocks[0][1]) / NS / wall}
    return report


def _released_once_stopped(host) -> int:
    """`released` of the second /diagnostics that reports emitting false (a
    release the loop decided on before the stop is counted by then)."""
    found = []

    def stopped():
        with host.lock:
            values = [{kv.key: kv.value for kv in msg.status[0].values}
                      for _, _, msg in host.diagnostics]
        released = [int(v["released"]) for v in values if v.get("emitting") == "False"]
        found[:] = released[1:2]
        return bool(found)
    wait_until(stopped, 30, "two diagnostics with emitting false")
    return found[0]


def case_emitter(host, out: Path, rock: str) -> dict:
    rate = 0.005                                # releases per second of sim time
    sim = simulator_params(rock, clock_mode="paced", real_time_factor=500.0,
                           release_rate=rate, count=0, workers=2, clock_rate=20.0,
                           max_publish_rate=50000.0)
    procs = [start("simulator_node", sim, out / "simulator.log")]
    report = {"rate": rate}
    try:
        wait_until(lambda: len(host.inertia) >= 3, 60, "releases")
        time.sleep(8.0)
        answer = host.call(SetBool, "/simulator/set_emitting", SetBool.Request(data=False))
        report["set_emitting"] = answer.success
        # the releases made before the stop, as the simulator counts them once it
        # reports emitting false; all of them received before they are compared
        released = _released_once_stopped(host)
        wait_until(lambda: len(set(ids_of(host.inertia))) >= released, 60,
                   "the inertia of every release before the stop")
        with host.lock:
            ids_before = set(ids_of(host.inertia))
        # the flights in flight reach their final states, however long that takes
        wait_until(lambda: ids_before <= set(final_ids(host)), 240, "the flights to end")
        time.sleep(2.0)                         # no new id in 1,000 s of sim more
        with host.lock:
            report["new_ids_after_stop"] = sorted(set(ids_of(host.inertia)) - ids_before)
            finished = set(final_ids(host))
        report["released_before_stop"] = len(ids_before)
        report["unfinished_after_stop"] = sorted(ids_before - finished)
        one = host.call(Trigger, "/simulator/release_one", Trigger.Request())
        report["release_one"] = [one.success, one.message]
        wait_until(lambda: one.success and int(one.message) in final_ids(host), 60,
                   "the released one's final state")
        report["release_one_samples"] = sum(1 for i in ids_of(host.odometry)
                                            if i == int(one.message))
        time.sleep(1.5)
    finally:
        stop_all(procs)
    with host.lock:
        release_stamps = sorted(conv.stamp_to_ns(m.header.stamp) for _, _, m in host.inertia)
        odometry = {}
        for _, _, m in host.odometry:
            odometry.setdefault(conv.stamp_to_ns(m.header.stamp), {})[
                conv.meteoroid_id_of(m)] = m
        swarms = [m for _, _, m in host.swarm]
        diagnostics = [m for _, _, m in host.diagnostics]
    # releases in the emitting window, past the first and before the stop
    lo, hi = release_stamps[1], release_stamps[len(ids_before) - 1]
    report["window_releases"] = sum(1 for s in release_stamps if lo < s <= hi)
    report["window_s"] = (hi - lo) / NS
    # each swarm point is the odometry of its meteoroid at the tick's stamp plus
    # the point's time_offset; every odometry sample of a tick is in its swarm
    mismatches, widest, in_swarms = 0, 0, set()
    for msg in swarms:
        stamp = conv.stamp_to_ns(msg.header.stamp)
        points = swarm.swarm_points(msg)
        widest = max(widest, len(points))
        for p in points:
            at = stamp + int(round(p["time_offset"] * NS))
            m = odometry.get(at, {}).get(int(p["id"]))
            if m is None:
                mismatches += 1
                continue
            in_swarms.add((int(p["id"]), at))
            q = m.pose.pose.position
            v = conv.odometry_velocity_comet(m)
            if max(abs(p["x"] - q.x), abs(p["y"] - q.y), abs(p["z"] - q.z)) > \
                    1e-9 * max(1.0, abs(q.x) + abs(q.y) + abs(q.z)) or \
                    max(abs(p["vx"] - v[0]), abs(p["vy"] - v[1]), abs(p["vz"] - v[2])) > 1e-9 \
                    or not 0.0 <= p["time_offset"] < 60.0:
                mismatches += 1
    # a flight's samples but its last (where it left the domain) are all in swarms
    last = {}
    for stamp, at in odometry.items():
        for i in at:
            last[i] = max(last.get(i, 0), stamp)
    missing = sum(1 for stamp, at in odometry.items() for i in at
                  if stamp != last[i] and (i, stamp) not in in_swarms
                  and i in {int(q) for m in swarms for q in swarm.swarm_points(m)["id"]})
    report.update(swarms=len(swarms), widest_swarm=widest, swarm_mismatches=mismatches,
                  swarm_missing=missing)
    keys = set()
    for msg in diagnostics:
        for status in msg.status:
            keys |= {kv.key for kv in status.values}
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values} if diagnostics else {}
    report.update(diagnostics=len(diagnostics), diagnostic_keys=sorted(keys),
                  last_diagnostics=last)
    return report


def case_waiting(_host, out: Path, rock: str) -> dict:
    """wait_for_subscribers counts final-state subscribers only: a listener of
    the odometry alone does not start the simulator (it gives up after
    subscriber_timeout, naming the stream); one of the final states does."""
    from rclpy.node import Node as PlainNode
    report = {}
    for listens in ("odometry", "final_state"):
        node = PlainNode(f"listener_{listens}")
        finals = []
        if listens == "odometry":
            node.create_subscription(Odometry, "meteorot/odometry", lambda m: None, DEEP)
        else:
            node.create_subscription(DiagnosticArray, "meteorot/final_state",
                                     finals.append, LATCHED)
        log = out / f"simulator-{listens}.log"
        proc = start("simulator_node", simulator_params(
            rock, count=1, exit_when_done=True, subscriber_timeout=3.0), log)
        try:
            deadline = time.monotonic() + 180      # bounds a hang, nothing else
            while proc.poll() is None and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            report[listens] = {"status": proc.poll(), "final_states": len(finals),
                               "log": log.read_text()[-1500:]}
        finally:
            stop_all([proc])
            node.destroy_node()
    return report


CASES = {"waiting": case_waiting, "lifecycle": case_lifecycle, "refused": case_refused, "follow": case_follow,
         "paced": case_paced, "emitter": case_emitter}


def main():
    case, out, rock = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
    out.mkdir(parents=True, exist_ok=True)
    rclpy.init()
    if case == "waiting":                   # no host: its subscriptions would count
        print(json.dumps(case_waiting(None, out, rock)), flush=True)
        os._exit(0)
    host = Host(subscribe_wrench=case != "emitter")
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(host)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        report = CASES[case](host, out, rock)
    finally:
        executor.shutdown(timeout_sec=2.0)
    print(json.dumps(report), flush=True)
    os._exit(0)


if __name__ == "__main__":
    main()
