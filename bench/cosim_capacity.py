"""How many meteoroids the simulator keeps in flight on a paced clock, and how fast.

    python bench/cosim_capacity.py capacity [--in-flight 25,50,100,200,400]
    python bench/cosim_capacity.py factor [--in-flight 100] [--factors 1,10,100,1000]
    python bench/cosim_capacity.py soak --in-flight N [--minutes 10]

Not a CI test (minutes per trial). Real processes over real DDS kept on this
host (a fresh ROS_DOMAIN_ID, loopback only: `meteorot_ros.ros.dds`): a
`simulator` process in clock_mode paced, D = 1 cm from the library shapes,
`workers` integrator processes, the swarm at `--swarm-hz` ticks per second of
wall time (sample_interval = real_time_factor / swarm_hz), and this process
as the host: it subscribes to the final states, the odometry, the swarm and
/diagnostics, as a space simulation would.

A trial releases meteoroids (release_rate set so the integrators keep up,
max_in_flight = the target) until `in_flight` in /diagnostics reaches the
target, then watches `--window` s of wall time: late samples (the
simulator's own count: a sample published more than one /clock period after
its stamp), the real-time factor achieved (sim time per wall second from
the /clock it receives), swarm messages per second and their width, odometry
per second. It passes with no late sample in the window and the factor
achieved within 5 %. `capacity` raises the number in flight at factor 1
until a trial fails; `factor` raises the factor at a fixed number in flight.

`soak` runs the first figure for --minutes with the statistics node recording
a bag (final states, inertia, swarm, odometry, with use_sim_time): flights
cut at max_time = 120 s of sim time (a final state with outcome time_limit)
and released at in_flight / 120 per second, so that about `in_flight` are in
flight while meteoroids end all the time and the population ends with the
soak. It reports the recorder's memory growth per minute (after the first
minute), messages published against recorded per topic, late samples, and
final states received against released.

Prints one JSON object per trial and a summary line; --json FILE writes them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soak import rss_kib  # noqa: E402  (bench/soak.py: VmRSS of a process)

NS = 1_000_000_000
SOAK_FLIGHT = 120.0     # s of sim time: the soak's flights end at max_time


def _value(v) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def start_node(module, params, env, log):
    command = [sys.executable, "-m", f"meteorot_ros.ros.{module}", "--ros-args"]
    for k, v in params.items():
        command += ["-p", f"{k}:={_value(v)}"]
    return subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)


class Host:
    """The host side: subscriptions and counters (rclpy, this process)."""

    def __init__(self, odometry: bool = False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import PointCloud2
        from std_srvs.srv import SetBool
        self.SetBool = SetBool
        rclpy.init()
        self.node = Node("host")
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10_000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
        latched = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.lock = threading.Lock()
        self.reset()
        n = self.node
        n.create_subscription(DiagnosticArray, "meteorot/final_state", self._final, latched)
        if odometry:                         # a host reads the swarm; a recorder all
            n.create_subscription(Odometry, "meteorot/odometry", self._odometry, deep)
        n.create_subscription(PointCloud2, "meteorot/swarm", self._swarm, deep)
        n.create_subscription(Clock, "/clock", self._clock, deep)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._diagnostics, deep)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def reset(self):
        with self.lock:
            self.finals = 0
            self.odometry = 0
            self.swarms, self.swarm_points = 0, 0
            self.clock = None                    # (wall, sim ns) of the latest /clock
            self.diag = {}

    def _final(self, msg):
        with self.lock:
            self.finals += sum(1 for s in msg.status if s.name != "population_complete")

    def _odometry(self, msg):
        with self.lock:
            self.odometry += 1

    def _swarm(self, msg):
        with self.lock:
            self.swarms += 1
            self.swarm_points += msg.width

    def _clock(self, msg):
        with self.lock:
            self.clock = (time.monotonic(), msg.clock.sec * NS + msg.clock.nanosec)

    def _diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith("meteorot:"):
                with self.lock:
                    self.diag = {kv.key: kv.value for kv in status.values}

    def snapshot(self) -> dict:
        with self.lock:
            return {"wall": time.monotonic(), "finals": self.finals, "odometry": self.odometry,
                    "swarms": self.swarms, "swarm_points": self.swarm_points,
                    "clock": self.clock, "diag": dict(self.diag)}

    def set_parameter(self, node: str, name: str, value: float):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        client = self.node.create_client(SetParameters, f"/{node}/set_parameters")
        client.wait_for_service(timeout_sec=30)
        request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
        future = client.call_async(request)
        while not future.done():
            time.sleep(0.01)
        return future.result()


def trial(host, env, out: Path, *, in_flight, factor, swarm_hz, window, workers,
          ramp_timeout, settle=10.0, record=False, soak_minutes=0.0,
          recorder_in_loop=False) -> dict:
    """One trial at `in_flight` meteoroids and real-time factor `factor`
    (recorder_in_loop: the statistics node records every stream meanwhile)."""
    host.reset()
    sample_interval = factor / swarm_hz
    # releases fast enough to reach the target within half a flight (a 1 cm
    # flight lasts about 5,000 s of sim time), but no faster than the
    # integrators give them: about 1.5 flights per wall second and worker at
    # 10 Hz sampling, measured here (the ramp's lateness is reported apart)
    release_rate = max(1.2 * workers, 2.0 * in_flight * factor / 5000.0) / factor
    count = 0
    extra = {}
    if record:
        # the soak: flights cut at SOAK_FLIGHT s of sim time (outcome
        # time_limit, a final state like any other), released at the rate that
        # keeps `in_flight` in flight, so that meteoroids end all the time and
        # the population ends after --minutes: the whole stream is counted
        release_rate = in_flight / SOAK_FLIGHT
        count = int(release_rate * soak_minutes * 60.0 * factor)
        extra = {"max_time": SOAK_FLIGHT}
    params = {"clock_mode": "paced", "real_time_factor": float(factor), "clock_rate": 50.0,
              "sample_interval": sample_interval, "release_rate": release_rate,
              "max_in_flight": 2 * in_flight if record else in_flight, "count": count,
              **extra,
              "workers": workers, "markers": False, "max_publish_rate": 1.0e6,
              "wait_for_subscribers": 1 + int(record or recorder_in_loop),
              "exit_when_done": True,
              "trajectory_depth": 100_000, "seed": 11, "diagnostics_period": 1.0,
              "ack_timeout": 600.0}
    logs = []
    procs = []
    recorder = None
    if record or recorder_in_loop:
        log = open(out / f"statistics-{in_flight}-{factor:g}.log", "w")
        logs.append(log)
        recorder = start_node("statistics_node", {
            "bag_path": str(out / f"bag-{in_flight}-{factor:g}"),
            "summary_file": str(out / "summary.json"),
            "n_bootstrap": 0, "summary_period": 60.0, "drain_timeout": 300.0,
            "use_sim_time": True,
            "topics": "[meteorot/final_state,meteorot/inertia,meteorot/odometry,"
                      "meteorot/swarm]"}, env, log)
        procs.append(recorder)
    log = open(out / f"simulator-{in_flight}-{factor:g}.log", "w")
    logs.append(log)
    simulator = start_node("simulator_node", params, env, log)
    procs.append(simulator)
    result = {"in_flight": in_flight, "factor": factor, "swarm_hz": swarm_hz,
              "sample_interval": sample_interval, "workers": workers,
              "recorder_in_loop": bool(record or recorder_in_loop)}
    try:
        started = time.monotonic()
        while time.monotonic() - started < ramp_timeout:
            d = host.snapshot()["diag"]
            if d and int(d.get("in_flight", 0)) >= in_flight:
                break
            if record and d and float(d.get("sim_time", 0.0)) > SOAK_FLIGHT + 1.0:
                break                           # the soak: past the first flight time
            if simulator.poll() is not None:
                raise RuntimeError(f"the simulator ended: {simulator.returncode}")
            time.sleep(0.2)
        else:
            result.update(ok=False, why=f"never {in_flight} in flight in {ramp_timeout} s",
                      recorder_in_loop=recorder_in_loop,
                          diagnostics=host.snapshot()["diag"])
            return result
        result["ramp_s"] = round(time.monotonic() - started, 1)
        # past the ramp, the integrators fill their queue ahead (12 flights with 2
        # workers) and then idle until a flight ends: the window starts after that
        time.sleep(settle)
        first = host.snapshot()
        rss = []
        duration = window if not soak_minutes else soak_minutes * 60.0 - SOAK_FLIGHT
        end = time.monotonic() + duration
        in_flight_seen = []
        while time.monotonic() < end:
            in_flight_seen.append(int(host.snapshot()["diag"].get("in_flight", 0)))
            time.sleep(min(5.0, max(0.0, end - time.monotonic())))
            if recorder is not None:
                rss.append((round(time.monotonic() - first["wall"], 1), rss_kib(recorder.pid)))
        last = host.snapshot()
        wall = last["wall"] - first["wall"]
        late = int(last["diag"]["late_samples"]) - int(first["diag"]["late_samples"])
        clock_wall = last["clock"][0] - first["clock"][0]
        # no /clock reached the host over the window: the graph is overloaded
        achieved = ((last["clock"][1] - first["clock"][1]) / NS / clock_wall
                    if clock_wall > 0 else 0.0)
        result.update(
            window_s=round(wall, 1), late_in_window=late,
            late_in_ramp=int(first["diag"]["late_samples"]),
            lateness_max_s=float(last["diag"].get("lateness_max_s", "nan")),
            factor_achieved=round(achieved, 4),
            in_flight_end=int(last["diag"]["in_flight"]),
            in_flight_min_max=[min(in_flight_seen), max(in_flight_seen)],
            swarm_per_s=round((last["swarms"] - first["swarms"]) / wall, 2),
            swarm_width=round((last["swarm_points"] - first["swarm_points"])
                              / max(1, last["swarms"] - first["swarms"]), 1),
            odometry_per_s=round((last["odometry"] - first["odometry"]) / wall, 1),
            load_average=os.getloadavg())
        result["ok"] = late == 0 and abs(achieved / factor - 1.0) <= 0.05
        if record:
            result["recorder_rss_kib"] = rss
            after = [(t, r) for t, r in rss if t >= 60.0 and r is not None]
            if len(after) >= 2:
                result["recorder_growth_kib_per_min"] = round(
                    (after[-1][1] - after[0][1]) / ((after[-1][0] - after[0][0]) / 60.0), 1)
            # the last releases fly their SOAK_FLIGHT s; then the population completes
            simulator.wait(timeout=1200)
            recorder.wait(timeout=600)
            summary = json.loads((out / "summary.json").read_text())
            expected, counts = summary.get("expected", {}), summary.get("counts", {})
            # loss over the topics the recorder subscribes to (the others, /clock
            # and the wrench here, it was not asked to record)
            result.update(published=expected, recorded=counts,
                          lost={t: n - counts.get(t, 0) for t, n in expected.items()
                                if t in counts and counts[t] != n},
                          final_states_received=host.snapshot()["finals"],
                          released=count,
                          meteoroids_in_summary=summary.get("meteoroids"))
        return result
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.send_signal(2)
        for proc in procs:
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
        for log in logs:
            log.close()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mode", choices=("capacity", "factor", "soak"))
    parser.add_argument("--in-flight", default="25,50,100,200,400",
                        help="comma-separated numbers in flight (factor, soak: the first)")
    parser.add_argument("--factors", default="1,10,100,1000,10000")
    parser.add_argument("--swarm-hz", type=float, default=10.0)
    parser.add_argument("--window", type=float, default=60.0)
    parser.add_argument("--workers", type=int, default=2,
                        help="integrator processes (1: in the node process itself, where "
                             "each compiled call holds the GIL while samples wait)")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--ramp-timeout", type=float, default=900.0)
    parser.add_argument("--settle", type=float, default=10.0,
                        help="seconds between reaching the target and the window")
    parser.add_argument("--recorder", action="store_true",
                        help="capacity, factor: the statistics node records final states, "
                             "inertia, odometry and the swarm during each trial")
    parser.add_argument("--out", help="folder for logs and the soak's bag")
    parser.add_argument("--json", help="also write the trials here")
    args = parser.parse_args(argv)

    from meteorot_ros.ros import dds
    out = Path(args.out or tempfile.mkdtemp(prefix="meteorot-cosim-"))
    out.mkdir(parents=True, exist_ok=True)
    claim = dds.claim_domain_id()
    env = dds.isolated_env(claim.domain_id, base={**os.environ, "PYTHONPATH": str(ROOT)})
    dds.apply_to_current_process(claim.domain_id)
    host = Host()
    counts = [int(n) for n in args.in_flight.split(",")]
    trials = []
    common = dict(swarm_hz=args.swarm_hz, window=args.window, workers=args.workers,
                  ramp_timeout=args.ramp_timeout, settle=args.settle)
    looped = dict(common, recorder_in_loop=args.recorder)
    if args.mode == "capacity":
        for n in counts:
            trials.append(trial(host, env, out, in_flight=n, factor=1.0, **looped))
            print(json.dumps(trials[-1]), flush=True)
            if not trials[-1]["ok"]:
                break
        passed = [t["in_flight"] for t in trials if t["ok"]]
        summary = (f"most in flight at real-time factor 1, swarm {args.swarm_hz:g} Hz, no late "
                   f"sample: {max(passed) if passed else 'none of'} "
                   f"(tried {', '.join(str(t['in_flight']) for t in trials)})")
    elif args.mode == "factor":
        for factor in [float(f) for f in args.factors.split(",")]:
            trials.append(trial(host, env, out, in_flight=counts[0], factor=factor, **looped))
            print(json.dumps(trials[-1]), flush=True)
            if not trials[-1]["ok"]:
                break
        passed = [t["factor"] for t in trials if t["ok"]]
        tried = ", ".join(f"{t['factor']:g}" for t in trials)
        summary = (f"highest real-time factor at {counts[0]} in flight, no late sample: "
                   f"{max(passed) if passed else 'none of'} (tried {tried})")
    else:
        trials.append(trial(host, env, out, in_flight=counts[0], factor=1.0, record=True,
                            soak_minutes=args.minutes, **common))
        t = trials[-1]
        print(json.dumps(t), flush=True)
        summary = (f"soak {args.minutes:g} min at {counts[0]} in flight: late "
                   f"{t.get('late_in_window')}, recorder growth "
                   f"{t.get('recorder_growth_kib_per_min')} KiB/min, lost {t.get('lost')}, "
                   f"final states {t.get('final_states_received')} of {t.get('released')}")
    print(summary, flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"trials": trials, "summary": summary}, indent=1))
    claim.release()
    os._exit(0)


if __name__ == "__main__":
    main()
